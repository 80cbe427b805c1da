// A servobench::server::Service running on its own thread, for the loopback
// tests: started by the constructor (a failed Start is a test failure that
// carries the service's message; check started() before using it), stopped
// and joined by Stop() or the destructor. With options.port = 0 it listens
// on a free port, which port() reports. Only tests that link
// servobench::service may include this.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <thread>

#include <gtest/gtest.h>

#include "servobench/server/service/service.h"

namespace servobench::testing {

class RunningService {
 public:
  explicit RunningService(const server::ServiceOptions& options)
      : service_(std::make_unique<server::Service>(options)) {
    const Status start = service_->Start();
    started_ = start.ok();
    EXPECT_TRUE(started_) << start.error().message;
    if (started_) thread_ = std::thread([this] { service_->Run(); });
  }
  ~RunningService() { Stop(); }
  RunningService(const RunningService&) = delete;
  RunningService& operator=(const RunningService&) = delete;

  // Stops the service and joins its thread (nothing when it never started
  // or is already stopped).
  void Stop() {
    if (thread_.joinable()) {
      service_->Stop();
      thread_.join();
    }
  }
  bool started() const { return started_; }
  std::uint16_t port() const { return service_->port(); }
  server::Service& service() { return *service_; }

 private:
  std::unique_ptr<server::Service> service_;
  bool started_ = false;
  std::thread thread_;
};

}  // namespace servobench::testing
