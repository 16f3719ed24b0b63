#include "appl/sim/mjcf.h"

#include <cmath>

#include "appl/core/strings.h"

namespace appl::sim {
namespace {
std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}
}  // namespace

XmlElement& XmlElement::Set(const std::string& key, const std::string& value) {
  for (auto& kv : attrs_) {
    if (kv.first == key) {
      kv.second = value;
      return *this;
    }
  }
  attrs_.emplace_back(key, value);
  return *this;
}

XmlElement& XmlElement::Set(const std::string& key, double value) {
  return Set(key, FormatDouble(value));
}
XmlElement& XmlElement::Set(const std::string& key, int value) {
  return Set(key, std::to_string(value));
}
XmlElement& XmlElement::Set(const std::string& key, std::initializer_list<double> values) {
  return Set(key, FormatVec(values));
}
XmlElement& XmlElement::Set(const std::string& key, const Eigen::Vector3d& v) {
  return Set(key, FormatVec(Eigen::VectorXd(v)));
}
XmlElement& XmlElement::Set(const std::string& key, const Eigen::Vector4d& v) {
  return Set(key, FormatVec(Eigen::VectorXd(v)));
}

std::string XmlElement::Get(const std::string& key) const {
  for (const auto& kv : attrs_)
    if (kv.first == key) return kv.second;
  return "";
}

XmlElement& XmlElement::Add(std::string tag) {
  children_.push_back(std::make_unique<XmlElement>(std::move(tag)));
  return *children_.back();
}

XmlElement& XmlElement::Child(const std::string& tag) {
  for (auto& c : children_)
    if (c->tag_ == tag) return *c;
  return Add(tag);
}

XmlElement* XmlElement::FindByName(const std::string& name) {
  if (Get("name") == name) return this;
  for (auto& c : children_) {
    if (XmlElement* found = c->FindByName(name)) return found;
  }
  return nullptr;
}

std::string XmlElement::ToString() const {
  std::string out;
  Write(out, 0);
  return out;
}

void XmlElement::Write(std::string& out, int depth) const {
  out.append(2 * depth, ' ');
  out += '<';
  out += tag_;
  for (const auto& kv : attrs_) {
    out += ' ';
    out += kv.first;
    out += "=\"";
    out += Escape(kv.second);
    out += '"';
  }
  if (children_.empty()) {
    out += "/>\n";
    return;
  }
  out += ">\n";
  for (const auto& c : children_) c->Write(out, depth + 1);
  out.append(2 * depth, ' ');
  out += "</" + tag_ + ">\n";
}

std::string FormatVec(std::initializer_list<double> values) {
  std::string out;
  for (double v : values) {
    if (!out.empty()) out += ' ';
    out += FormatDouble(v);
  }
  return out;
}

std::string FormatVec(const Eigen::VectorXd& values) {
  std::string out;
  for (Eigen::Index i = 0; i < values.size(); ++i) {
    if (i) out += ' ';
    out += FormatDouble(values[i]);
  }
  return out;
}

Eigen::Vector4d YawQuat(double yaw) {
  return Eigen::Vector4d(std::cos(0.5 * yaw), 0.0, 0.0, std::sin(0.5 * yaw));
}

}  // namespace appl::sim
