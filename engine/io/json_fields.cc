#include "engine/io/json_fields.h"

#include <cmath>
#include <fstream>
#include <sstream>
#include <system_error>

namespace fracrecon::io::json_fields {

namespace {

std::string TypeName(const nlohmann::json& value) { return value.type_name(); }

std::string FormatNumber(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

}  // namespace

std::string Join(const std::string& parent, std::string_view key) {
  if (parent.empty()) return std::string(key);
  return parent + "." + std::string(key);
}

std::string Index(const std::string& parent, size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

bool IsFragmentId(std::string_view id) {
  if (id.size() < 2 || id[0] != 'F') return false;
  for (size_t i = 1; i < id.size(); ++i) {
    if (id[i] < '0' || id[i] > '9') return false;
  }
  return true;
}

void FieldReader::Fail(const std::string& field, const std::string& problem) {
  if (failed_) return;
  failed_ = true;
  message_ = source_ + ": " + (field.empty() ? std::string("(document)") : field) + ": " + problem;
}

bool FieldReader::CheckSchema(const nlohmann::json& doc, std::string_view expected, std::string& schema) {
  if (!doc.is_object()) {
    Fail("", "expected a JSON object at the top level");
    return false;
  }
  if (auto v = String(doc, "", "schema", true)) {
    schema = *v;
    if (*v != expected) Fail("schema", "\"" + *v + "\" is not \"" + std::string(expected) + "\"");
  }
  return ok();
}

const nlohmann::json* FieldReader::Member(const nlohmann::json& object, const std::string& path,
                                          std::string_view key, bool required) {
  if (!object.is_object()) {
    Fail(path, "expected an object, found " + TypeName(object));
    return nullptr;
  }
  const auto it = object.find(key);
  if (it == object.end()) {
    if (required) Fail(Join(path, key), "missing required field");
    return nullptr;
  }
  return &*it;
}

const nlohmann::json* FieldReader::Object(const nlohmann::json& object, const std::string& path,
                                          std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return nullptr;
  if (!v->is_object()) {
    Fail(Join(path, key), "expected an object, found " + TypeName(*v));
    return nullptr;
  }
  return v;
}

const nlohmann::json* FieldReader::Array(const nlohmann::json& object, const std::string& path,
                                         std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return nullptr;
  if (!v->is_array()) {
    Fail(Join(path, key), "expected an array, found " + TypeName(*v));
    return nullptr;
  }
  return v;
}

std::optional<std::string> FieldReader::AsString(const nlohmann::json& value, const std::string& path) {
  if (!value.is_string()) {
    Fail(path, "expected a string, found " + TypeName(value));
    return std::nullopt;
  }
  return value.get<std::string>();
}

std::optional<double> FieldReader::AsNumber(const nlohmann::json& value, const std::string& path,
                                            const Range& range) {
  if (!value.is_number()) {
    Fail(path, "expected a number, found " + TypeName(value));
    return std::nullopt;
  }
  const double v = value.get<double>();
  if (!std::isfinite(v)) {
    Fail(path, "not a finite number");
    return std::nullopt;
  }
  if (range.minimum && v < *range.minimum) {
    Fail(path, FormatNumber(v) + " is below the minimum " + FormatNumber(*range.minimum));
    return std::nullopt;
  }
  if (range.maximum && v > *range.maximum) {
    Fail(path, FormatNumber(v) + " is above the maximum " + FormatNumber(*range.maximum));
    return std::nullopt;
  }
  return v;
}

std::optional<int64_t> FieldReader::AsInteger(const nlohmann::json& value, const std::string& path,
                                              const Range& range) {
  if (value.is_number_integer()) {
    // Unsigned values above int64 range are out of any range we accept.
    if (value.is_number_unsigned() && value.get<uint64_t>() > static_cast<uint64_t>(INT64_MAX)) {
      Fail(path, "integer out of range");
      return std::nullopt;
    }
    const int64_t v = value.get<int64_t>();
    if (range.minimum && static_cast<double>(v) < *range.minimum) {
      Fail(path, std::to_string(v) + " is below the minimum " + FormatNumber(*range.minimum));
      return std::nullopt;
    }
    if (range.maximum && static_cast<double>(v) > *range.maximum) {
      Fail(path, std::to_string(v) + " is above the maximum " + FormatNumber(*range.maximum));
      return std::nullopt;
    }
    return v;
  }
  if (value.is_number_float()) {
    const double d = value.get<double>();
    if (std::isfinite(d) && d == std::floor(d) && std::abs(d) < 9.0e15) {
      return AsInteger(nlohmann::json(static_cast<int64_t>(d)), path, range);
    }
    Fail(path, "expected an integer, found " + FormatNumber(d));
    return std::nullopt;
  }
  Fail(path, "expected an integer, found " + TypeName(value));
  return std::nullopt;
}

std::optional<std::string> FieldReader::String(const nlohmann::json& object, const std::string& path,
                                               std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  return AsString(*v, Join(path, key));
}

std::optional<double> FieldReader::Number(const nlohmann::json& object, const std::string& path,
                                          std::string_view key, bool required, const Range& range) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  return AsNumber(*v, Join(path, key), range);
}

std::optional<int64_t> FieldReader::Integer(const nlohmann::json& object, const std::string& path,
                                            std::string_view key, bool required, const Range& range) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  return AsInteger(*v, Join(path, key), range);
}

std::optional<bool> FieldReader::Bool(const nlohmann::json& object, const std::string& path,
                                      std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  if (!v->is_boolean()) {
    Fail(Join(path, key), "expected true or false, found " + TypeName(*v));
    return std::nullopt;
  }
  return v->get<bool>();
}

std::optional<Eigen::Vector3d> FieldReader::Vec3(const nlohmann::json& object, const std::string& path,
                                                 std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  const std::string field = Join(path, key);
  if (!v->is_array() || v->size() != 3) {
    Fail(field, "not a list of 3 numbers");
    return std::nullopt;
  }
  Eigen::Vector3d out;
  for (int i = 0; i < 3; ++i) {
    const auto x = AsNumber((*v)[static_cast<size_t>(i)], Index(field, static_cast<size_t>(i)));
    if (!x) return std::nullopt;
    out[i] = *x;
  }
  return out;
}

template <int N>
std::optional<Eigen::Matrix<double, N, N>> FieldReader::SquareMatrix(const nlohmann::json& object,
                                                                     const std::string& path,
                                                                     std::string_view key, bool required) {
  const nlohmann::json* v = Member(object, path, key, required);
  if (v == nullptr) return std::nullopt;
  const std::string field = Join(path, key);
  const std::string shape = "not a " + std::to_string(N) + "x" + std::to_string(N) + " matrix";
  if (!v->is_array() || v->size() != static_cast<size_t>(N)) {
    Fail(field, shape + " (expected " + std::to_string(N) + " rows of " + std::to_string(N) + " numbers)");
    return std::nullopt;
  }
  Eigen::Matrix<double, N, N> m;
  for (int r = 0; r < N; ++r) {
    const nlohmann::json& row = (*v)[static_cast<size_t>(r)];
    if (!row.is_array() || row.size() != static_cast<size_t>(N)) {
      Fail(Index(field, static_cast<size_t>(r)),
           shape + " (row " + std::to_string(r) + " is not " + std::to_string(N) + " numbers)");
      return std::nullopt;
    }
    for (int c = 0; c < N; ++c) {
      const auto x = AsNumber(row[static_cast<size_t>(c)],
                              Index(Index(field, static_cast<size_t>(r)), static_cast<size_t>(c)));
      if (!x) return std::nullopt;
      m(r, c) = *x;
    }
  }
  return m;
}

std::optional<Eigen::Matrix3d> FieldReader::Matrix3(const nlohmann::json& object, const std::string& path,
                                                    std::string_view key, bool required) {
  return SquareMatrix<3>(object, path, key, required);
}

std::optional<Eigen::Matrix4d> FieldReader::Matrix4(const nlohmann::json& object, const std::string& path,
                                                    std::string_view key, bool required) {
  return SquareMatrix<4>(object, path, key, required);
}

nlohmann::json ToJson(const Eigen::Vector3d& v) { return nlohmann::json::array({v.x(), v.y(), v.z()}); }

nlohmann::json ToJson(const Eigen::Matrix3d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return rows;
}

nlohmann::json ToJson(const Eigen::Matrix4d& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) rows.push_back({m(r, 0), m(r, 1), m(r, 2), m(r, 3)});
  return rows;
}

Result<nlohmann::json> ReadJsonFile(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return MakeError(ErrorCode::kNotFound, path.string() + ": file not found");
  }
  if (std::filesystem::is_directory(path, ec)) {
    return MakeError(ErrorCode::kFormat, path.string() + ": is a directory, not a JSON file");
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return MakeError(ErrorCode::kIo, path.string() + ": cannot open for reading");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) return MakeError(ErrorCode::kIo, path.string() + ": read failed");
  try {
    return nlohmann::json::parse(text.str());
  } catch (const nlohmann::json::parse_error& e) {
    return MakeError(ErrorCode::kFormat, path.string() + ": not valid JSON: " + e.what());
  }
}

Status WriteTextFileAtomically(const std::filesystem::path& path, const std::string& text) {
  std::filesystem::path tmp = path;
  tmp += ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return MakeError(ErrorCode::kIo, path.string() + ": cannot open for writing");
    out << text;
    out.flush();
    if (!out) return MakeError(ErrorCode::kIo, path.string() + ": write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    return MakeError(ErrorCode::kIo, path.string() + ": cannot rename the temporary file: " + ec.message());
  }
  return {};
}

}  // namespace fracrecon::io::json_fields
