// Reading typed records from JSON with errors that name the place: "<where>/<key>: missing"
// or "<where>/<key>: unexpected value <json>".  Used at the edges where records written by
// APPL (session.json, condition.json, result files) are read back into structs.
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "appl/core/error.h"

namespace appl::agent {

/// j[key]; throws appl::Error "<where>/<key>: missing" when j is not an object holding it.
inline const nlohmann::json& JsonField(const nlohmann::json& j, const std::string& where, const char* key) {
  if (!j.is_object() || !j.contains(key)) throw Error(where + "/" + key + ": missing");
  return j.at(key);
}

/// j[key] as T; throws appl::Error naming the field when missing or of another type.
template <typename T>
T ReadField(const nlohmann::json& j, const std::string& where, const char* key) {
  const nlohmann::json& v = JsonField(j, where, key);
  try {
    return v.get<T>();
  } catch (const nlohmann::json::exception&) {
    throw Error(where + "/" + key + ": unexpected value " + v.dump());
  }
}

/// j[key] as T, or `fallback` when j has no such key; throws for a value of another type.
template <typename T>
T ReadFieldOr(const nlohmann::json& j, const std::string& where, const char* key, T fallback) {
  if (!j.is_object() || !j.contains(key)) return fallback;
  return ReadField<T>(j, where, key);
}

/// A string-or-null value (an optional id).
inline std::optional<std::string> ReadOptionalString(const nlohmann::json& v, const std::string& where) {
  if (v.is_null()) return std::nullopt;
  if (!v.is_string()) throw Error(where + ": expected a string or null, got " + v.dump());
  return v.get<std::string>();
}

inline nlohmann::json OptionalStringJson(const std::optional<std::string>& s) {
  return s ? nlohmann::json(*s) : nlohmann::json(nullptr);
}

}  // namespace appl::agent
