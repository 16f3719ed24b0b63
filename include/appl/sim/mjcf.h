// A small MJCF (MuJoCo XML) document builder.  Scenes are generated procedurally in C++
// from a sampled layout; the same layout always produces the byte-identical document
// (numbers are written as shortest round-trip decimals), so the document's hash
// identifies the scene.
#pragma once

#include <array>
#include <initializer_list>
#include <memory>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace appl::sim {

/// One XML element with ordered attributes and children.
class XmlElement {
 public:
  explicit XmlElement(std::string tag) : tag_(std::move(tag)) {}

  const std::string& tag() const { return tag_; }

  /// Sets (or replaces) an attribute; returns *this for chaining.
  XmlElement& Set(const std::string& key, const std::string& value);
  XmlElement& Set(const std::string& key, const char* value) {
    return Set(key, std::string(value));
  }
  XmlElement& Set(const std::string& key, double value);
  XmlElement& Set(const std::string& key, int value);
  XmlElement& Set(const std::string& key, std::initializer_list<double> values);
  XmlElement& Set(const std::string& key, const Eigen::Vector3d& v);
  XmlElement& Set(const std::string& key, const Eigen::Vector4d& v);

  /// Value of an attribute, or "" when absent.
  std::string Get(const std::string& key) const;

  /// Appends a child element and returns it.
  XmlElement& Add(std::string tag);
  /// First child with this tag, created when missing.
  XmlElement& Child(const std::string& tag);
  /// First descendant (depth first) whose attribute `name` equals `name`, or nullptr.
  XmlElement* FindByName(const std::string& name);

  /// Serializes with two-space indentation.
  std::string ToString() const;

 private:
  void Write(std::string& out, int depth) const;

  std::string tag_;
  std::vector<std::pair<std::string, std::string>> attrs_;
  std::vector<std::unique_ptr<XmlElement>> children_;
};

/// Space-separated shortest round-trip numbers: "0.1 -0.25 3".
std::string FormatVec(std::initializer_list<double> values);
std::string FormatVec(const Eigen::VectorXd& values);

/// Quaternion (w, x, y, z) of a rotation by `yaw` radians about world z.
Eigen::Vector4d YawQuat(double yaw);

}  // namespace appl::sim
