// Errors raised by the native core; bound to suture._native.FormatError.
#pragma once
#include <stdexcept>
#include <string>

namespace suture {

// `text` with every byte that does not belong to a well-formed UTF-8 sequence replaced by '?':
// an error may quote the input (a file name decoded from a URI), and Python's str of the message
// must not fail on it.
inline std::string valid_utf8(const std::string &text) {
  std::string out;
  out.reserve(text.size());
  const auto *s = reinterpret_cast<const unsigned char *>(text.data());
  const size_t n = text.size();
  for (size_t i = 0; i < n;) {
    const unsigned char c = s[i];
    size_t len = c < 0x80 ? 1 : (c >> 5) == 0x6 ? 2 : (c >> 4) == 0xE ? 3 : (c >> 3) == 0x1E ? 4 : 0;
    bool ok = len > 0 && i + len <= n;
    for (size_t k = 1; ok && k < len; ++k) ok = (s[i + k] & 0xC0) == 0x80;
    if (ok && len > 1) {  // no overlong forms, surrogates or code points past U+10FFFF
      unsigned cp = c & (0x7F >> len);
      for (size_t k = 1; k < len; ++k) cp = (cp << 6) | (s[i + k] & 0x3F);
      static const unsigned least[5] = {0, 0, 0x80, 0x800, 0x10000};
      ok = cp >= least[len] && cp <= 0x10FFFF && !(cp >= 0xD800 && cp <= 0xDFFF);
    }
    if (ok) {
      out.append(text, i, len);
      i += len;
    } else {
      out.push_back('?');
      ++i;
    }
  }
  return out;
}

struct FormatError : std::runtime_error {
  explicit FormatError(const std::string &what) : std::runtime_error(valid_utf8(what)) {}
};

}  // namespace suture
