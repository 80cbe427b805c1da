// The byte level of the protocol: UTF-8 validation and newline framing
// (protocol.h: FindInvalidUtf8, LineFramer).
#include "servobench/server/protocol/protocol.h"

#include <algorithm>

namespace servobench::server::protocol {

// ------------------------------------------------------------------ UTF-8

std::optional<std::size_t> FindInvalidUtf8(std::string_view bytes) {
  const auto* s = reinterpret_cast<const unsigned char*>(bytes.data());
  const std::size_t n = bytes.size();
  std::size_t i = 0;
  const auto cont = [&](std::size_t k, unsigned char lo = 0x80, unsigned char hi = 0xBF) {
    return k < n && s[k] >= lo && s[k] <= hi;
  };
  while (i < n) {
    const unsigned char c = s[i];
    if (c < 0x80) {
      ++i;
    } else if (c >= 0xC2 && c <= 0xDF) {   // C0, C1: overlong 2-byte forms
      if (!cont(i + 1)) return i;
      i += 2;
    } else if (c >= 0xE0 && c <= 0xEF) {
      // E0: second byte >= A0 (else overlong); ED: <= 9F (else a surrogate).
      const unsigned char lo = c == 0xE0 ? 0xA0 : 0x80;
      const unsigned char hi = c == 0xED ? 0x9F : 0xBF;
      if (!cont(i + 1, lo, hi) || !cont(i + 2)) return i;
      i += 3;
    } else if (c >= 0xF0 && c <= 0xF4) {
      // F0: second byte >= 90 (else overlong); F4: <= 8F (else > U+10FFFF).
      const unsigned char lo = c == 0xF0 ? 0x90 : 0x80;
      const unsigned char hi = c == 0xF4 ? 0x8F : 0xBF;
      if (!cont(i + 1, lo, hi) || !cont(i + 2) || !cont(i + 3)) return i;
      i += 4;
    } else {   // lone continuation byte, C0/C1, F5..FF
      return i;
    }
  }
  return std::nullopt;
}

// ----------------------------------------------------------------- framing

LineFramer::LineFramer(std::size_t max_line_bytes) : max_line_bytes_(max_line_bytes) {}

void LineFramer::Fail() {
  failed_ = true;
  buffer_.clear();
  buffer_.shrink_to_fit();
  head_ = scanned_ = partial_start_ = 0;
}

void LineFramer::Append(std::string_view bytes) {
  if (failed_ || overflow_ || bytes.empty()) return;
  // Drop popped bytes once they are at least half the buffer: amortized
  // O(1) per byte, however small the reads.
  if (head_ > 0 && head_ >= buffer_.size() / 2) {
    buffer_.erase(0, head_);
    scanned_ -= head_;
    partial_start_ -= head_;
    head_ = 0;
  }
  const std::size_t last_newline = bytes.rfind('\n');
  std::string_view tail = bytes;
  if (last_newline != std::string_view::npos) {
    buffer_.append(bytes.substr(0, last_newline + 1));
    partial_start_ = buffer_.size();
    tail = bytes.substr(last_newline + 1);
  }
  // +1: the line may still end in "\r\n".
  if (buffer_.size() - partial_start_ + tail.size() > max_line_bytes_ + 1) {
    overflow_ = true;
    buffer_.resize(partial_start_);
    scanned_ = std::min(scanned_, buffer_.size());
    return;
  }
  buffer_.append(tail);
}

LineFramer::Next LineFramer::Pop(std::string* line) {
  if (failed_) return Next::kTooLong;
  const std::size_t from = std::max(head_, scanned_);
  const std::size_t nl = buffer_.find('\n', from);
  if (nl == std::string::npos) {
    scanned_ = buffer_.size();
    if (overflow_) {
      Fail();
      return Next::kTooLong;
    }
    return Next::kNeedMore;
  }
  std::size_t end = nl;
  if (end > head_ && buffer_[end - 1] == '\r') --end;
  if (end - head_ > max_line_bytes_) {
    Fail();
    return Next::kTooLong;
  }
  line->assign(buffer_, head_, end - head_);
  head_ = nl + 1;
  scanned_ = head_;
  if (head_ == buffer_.size()) {   // everything consumed: reuse the storage from the start
    buffer_.clear();
    head_ = scanned_ = partial_start_ = 0;
  }
  return Next::kLine;
}

}  // namespace servobench::server::protocol
