#include "appl/core/schema.h"

#include <set>

#include "appl/core/error.h"
#include "appl/core/strings.h"

namespace appl {

std::string_view FieldKindName(FieldKind kind) {
  switch (kind) {
    case FieldKind::kPoint: return "point";
    case FieldKind::kVector: return "vector";
    case FieldKind::kQuat: return "quat";
    case FieldKind::kYaw: return "yaw";
    case FieldKind::kScalar: return "scalar";
  }
  return "?";
}

FieldKind ParseFieldKind(std::string_view name) {
  for (FieldKind k : {FieldKind::kPoint, FieldKind::kVector, FieldKind::kQuat, FieldKind::kYaw,
                      FieldKind::kScalar}) {
    if (FieldKindName(k) == name) return k;
  }
  throw Error(internal::Concat("field kind '", name,
                               "' is unknown (known: point, vector, quat, yaw, scalar)"));
}

ObservationSchema::ObservationSchema(std::string name, std::vector<FieldSpec> fields)
    : name_(std::move(name)), fields_(std::move(fields)) {
  APPL_CHECK(!name_.empty(), "observation schema: name is empty");
  std::set<std::string> seen;
  for (const auto& f : fields_) {
    APPL_CHECK(!f.name.empty(), "schema '", name_, "': a field has an empty name");
    APPL_CHECK(seen.insert(f.name).second, "schema '", name_, "': field '", f.name,
               "' appears twice");
    APPL_CHECK(f.dim >= 1, "schema '", name_, "': field '", f.name, "' has dim ", f.dim,
               "; expected >= 1");
    const int want = f.kind == FieldKind::kPoint || f.kind == FieldKind::kVector ? 3
                     : f.kind == FieldKind::kQuat                                 ? 4
                     : f.kind == FieldKind::kYaw                                  ? 2
                                                                                  : f.dim;
    APPL_CHECK(f.dim == want, "schema '", name_, "': field '", f.name, "' of kind ",
               FieldKindName(f.kind), " has dim ", f.dim, "; kind ", FieldKindName(f.kind),
               " requires dim ", want);
    offsets_.push_back(dim_);
    dim_ += f.dim;
  }
}

bool ObservationSchema::Has(std::string_view field) const {
  for (const auto& f : fields_)
    if (f.name == field) return true;
  return false;
}

int ObservationSchema::IndexOf(std::string_view field) const {
  for (size_t i = 0; i < fields_.size(); ++i)
    if (fields_[i].name == field) return static_cast<int>(i);
  std::vector<std::string> names;
  for (const auto& f : fields_) names.push_back(f.name);
  throw Error(internal::Concat("schema '", name_, "': no field '", field,
                               "' (known: ", Join(names, ", "), ")"));
}

int ObservationSchema::OffsetOf(std::string_view field) const { return offsets_[IndexOf(field)]; }

const FieldSpec& ObservationSchema::Field(std::string_view field) const {
  return fields_[IndexOf(field)];
}

nlohmann::json ObservationSchema::ToJson() const {
  nlohmann::json fields = nlohmann::json::array();
  for (size_t i = 0; i < fields_.size(); ++i) {
    const auto& f = fields_[i];
    fields.push_back({{"name", f.name},
                      {"dim", f.dim},
                      {"offset", offsets_[i]},
                      {"kind", std::string(FieldKindName(f.kind))},
                      {"frame", f.frame},
                      {"unit", f.unit},
                      {"meaning", f.meaning}});
  }
  return {{"name", name_}, {"dim", dim_}, {"fields", fields}};
}

ObservationSchema ObservationSchema::FromJson(const nlohmann::json& j) {
  APPL_CHECK(j.is_object(), "observation schema: expected a JSON object, got ", j.type_name());
  APPL_CHECK(j.contains("name") && j["name"].is_string(),
             "observation schema: missing string field 'name'");
  APPL_CHECK(j.contains("fields") && j["fields"].is_array(),
             "observation schema: missing array field 'fields'");
  std::vector<FieldSpec> fields;
  for (size_t i = 0; i < j["fields"].size(); ++i) {
    const auto& f = j["fields"][i];
    const std::string where = internal::Concat("observation schema: fields[", i, "]");
    APPL_CHECK(f.is_object() && f.contains("name") && f["name"].is_string() &&
                   f.contains("dim") && f["dim"].is_number_integer(),
               where, ": expected an object with string 'name' and integer 'dim'");
    FieldSpec spec;
    spec.name = f["name"].get<std::string>();
    spec.dim = f["dim"].get<int>();
    spec.kind = ParseFieldKind(f.value("kind", std::string("scalar")));
    spec.frame = f.value("frame", std::string());
    spec.unit = f.value("unit", std::string());
    spec.meaning = f.value("meaning", std::string());
    fields.push_back(std::move(spec));
  }
  ObservationSchema schema(j["name"].get<std::string>(), std::move(fields));
  if (j.contains("dim")) {
    APPL_CHECK(j["dim"].is_number_integer() && j["dim"].get<int>() == schema.dim(),
               "observation schema '", schema.name(), "': stated dim ", j["dim"].dump(),
               " does not match the sum of field dims ", schema.dim());
  }
  return schema;
}

std::string ObservationSchema::ToCanonicalString() const { return ToJson().dump(); }

bool ObservationSchema::operator==(const ObservationSchema& other) const {
  return ToCanonicalString() == other.ToCanonicalString();
}

}  // namespace appl
