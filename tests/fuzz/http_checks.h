// The HTTP fuzz target's check (the dashboard of servobench-server --http):
// the input is the bytes a client sends on one connection. They go through
// Beast's request parser with the server's limits, and each request read
// (up to four, pipelined) goes through the dashboard's router and
// authentication, exactly as http_server.cc's connections do, on two
// dashboards over one service whose store holds a finished and a failed
// job: one on loopback (no login), one that requires the token. Properties,
// beyond "does not crash":
//   - every request that is read, or refused as unreadable, gets an answer
//     (none waits forever), and the answer on the wire is valid HTTP that
//     Beast reads back: a status in [100, 599], a non-empty Content-Type,
//     Content-Length equal to the body;
//   - a 200 answers only a path of the dashboard's own set (its pages, its
//     API routes, the two embedded static files) and only for a stored job
//     id where the path names one: nothing else (no file, no traversal) is
//     ever served;
//   - on the dashboard that requires the token, a request carrying neither
//     the bearer token nor a session cookie the dashboard issued gets no
//     data: a 200 only from /login and /static/*, and no answer contains a
//     stored job's id or scenario name.
// Writes (submit, cancel, resubmit) go to a protocol address where nothing
// listens, so they end at once in the dashboard's `internal` error: the
// fuzzer exercises their parsing and checks, and no job ever runs.
#pragma once

#include <string_view>

#include "fuzz_checks.h"

namespace servobench::fuzz {

CheckResult CheckHttp(std::string_view input);

}  // namespace servobench::fuzz
