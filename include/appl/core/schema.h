// Observation schemas: every observation APPL produces is a flat vector of doubles whose
// layout is described by an ObservationSchema — an ordered list of named, typed fields.
// Later modules (prior programs, interfaces) refer to observation content only by field
// name, never by index.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace appl {

/// What a field's numbers are, so frame transformations can be checked.
enum class FieldKind {
  kPoint,   ///< a position (dim 3), transforms as a point
  kVector,  ///< a free vector / extent (dim 3), transforms by rotation only
  kQuat,    ///< an orientation quaternion (w, x, y, z), dim 4
  kYaw,     ///< a heading as (cos yaw, sin yaw) about world z, dim 2
  kScalar,  ///< a plain number or small fixed vector with no frame semantics
};

std::string_view FieldKindName(FieldKind kind);
/// Throws appl::Error naming the value and the known kinds.
FieldKind ParseFieldKind(std::string_view name);

/// One named field of an observation.
struct FieldSpec {
  std::string name;     ///< unique within the schema, e.g. "hand_pos"
  int dim = 1;          ///< number of doubles
  FieldKind kind = FieldKind::kScalar;
  std::string frame;    ///< "world" for geometric fields, "" for scalars
  std::string unit;     ///< "m", "rad", "1", ...
  std::string meaning;  ///< one sentence for humans and agents
};

/// An ordered list of fields; offsets follow the order.
class ObservationSchema {
 public:
  ObservationSchema() = default;
  /// Validates: unique non-empty names, dim >= 1, dims consistent with kinds.
  ObservationSchema(std::string name, std::vector<FieldSpec> fields);

  const std::string& name() const { return name_; }
  const std::vector<FieldSpec>& fields() const { return fields_; }
  /// Total number of doubles.
  int dim() const { return dim_; }

  bool Has(std::string_view field) const;
  /// Index of the field; throws appl::Error listing the known fields when absent.
  int IndexOf(std::string_view field) const;
  /// Offset of the field's first double in the flat observation.
  int OffsetOf(std::string_view field) const;
  const FieldSpec& Field(std::string_view field) const;

  nlohmann::json ToJson() const;
  static ObservationSchema FromJson(const nlohmann::json& j);
  /// Canonical JSON text (stable key order); equal schemas give equal text.
  std::string ToCanonicalString() const;

  bool operator==(const ObservationSchema& other) const;
  bool operator!=(const ObservationSchema& other) const { return !(*this == other); }

 private:
  std::string name_;
  std::vector<FieldSpec> fields_;
  std::vector<int> offsets_;
  int dim_ = 0;
};

}  // namespace appl
