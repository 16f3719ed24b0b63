// Content hashes (SHA-256, via OpenSSL) for artifacts and provenance.
#pragma once

#include <string>
#include <string_view>

namespace appl {

/// Lower-case hex SHA-256 of `bytes` (64 characters).
std::string Sha256Hex(std::string_view bytes);

}  // namespace appl
