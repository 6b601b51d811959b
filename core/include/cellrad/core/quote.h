#pragma once
// Echoing what a user gave (a token of a file, an option's value) in a message: quoted, capped,
// and with every byte that could act on a terminal or hide itself escaped, so a 10 MB token, a
// NUL or an escape sequence in a bad file prints as a short, readable, inert excerpt.
#include <cstddef>
#include <cstdio>
#include <string>
#include <string_view>

namespace cellrad {

/// Bytes of the echoed text at most (before escaping); longer text ends in "..." and its length.
inline constexpr std::size_t kQuoteMaxBytes = 40;

/// `'text'` with bytes outside printable ASCII (controls, DEL, every byte >= 0x80) as \xNN, a
/// backslash as \\ and a quote as \', cut after `max_bytes` input bytes.
inline std::string quote(std::string_view s, std::size_t max_bytes = kQuoteMaxBytes) {
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out = "'";
  const std::size_t n = s.size() < max_bytes ? s.size() : max_bytes;
  for (std::size_t i = 0; i < n; ++i) {
    const auto c = static_cast<unsigned char>(s[i]);
    if (c == '\\' || c == '\'') {
      out += '\\';
      out += static_cast<char>(c);
    } else if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  out += '\'';
  if (s.size() > n) out += "... (" + std::to_string(s.size()) + " bytes)";
  return out;
}

/// A number for a message: at most 6 significant digits ("%g"), so 1e308 prints as "1e+308"
/// and not as its 309 digits.
inline std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

}  // namespace cellrad
