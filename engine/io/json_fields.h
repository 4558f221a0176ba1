// Internal to engine/io: reading JSON documents field by field with errors
// that name the file and the field ("result.json: fragments[2].transform: not
// a 4x4 matrix"). Used by truth_io.cc and result_io.cc; not part of the
// module's public API.
//
// The reader records the FIRST problem and keeps going with fallback values,
// so that a parser can read a whole object linearly and check ok() once.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "engine/core/result.h"

namespace fracrecon::io::json_fields {

// "a" + "b" -> "a.b"; "" + "b" -> "b".
std::string Join(const std::string& parent, std::string_view key);
// "fragments" + 2 -> "fragments[2]".
std::string Index(const std::string& parent, size_t index);

// The contract's fragment id pattern ^F[0-9]+$ (checked by hand: std::regex
// is slow to build and trips GCC 12 false warnings under the sanitizers).
bool IsFragmentId(std::string_view id);

// Bounds for numbers; unset means unbounded.
struct Range {
  std::optional<double> minimum;
  std::optional<double> maximum;

  static Range AtLeast(double minimum) { return Range{minimum, std::nullopt}; }
  static Range Between(double minimum, double maximum) { return Range{minimum, maximum}; }
};

class FieldReader {
 public:
  // `source` prefixes every message: normally the file's path.
  explicit FieldReader(std::string source) : source_(std::move(source)) {}

  bool ok() const { return !failed_; }
  // The first problem as a kFormat error "<source>: <field>: <problem>".
  Error error() const { return MakeError(ErrorCode::kFormat, message_); }
  // Records a problem (the first one wins).
  void Fail(const std::string& field, const std::string& problem);
  // The opening of every document: a top-level object whose "schema" equals
  // `expected` (copied to `schema`). False (and a recorded problem) otherwise:
  // under another schema no other field can be trusted.
  bool CheckSchema(const nlohmann::json& doc, std::string_view expected, std::string& schema);

  // The member `key` of `object` (whose path is `path`), or nullptr when
  // absent; records "missing required field" when `required`.
  const nlohmann::json* Member(const nlohmann::json& object, const std::string& path, std::string_view key,
                               bool required);
  // The member as an object / array; nullptr (and a recorded problem) when
  // present with another type, or when required and absent.
  const nlohmann::json* Object(const nlohmann::json& object, const std::string& path, std::string_view key,
                               bool required);
  const nlohmann::json* Array(const nlohmann::json& object, const std::string& path, std::string_view key,
                              bool required);

  // Typed values of a member. Absent optional members give std::nullopt.
  std::optional<std::string> String(const nlohmann::json& object, const std::string& path,
                                    std::string_view key, bool required);
  std::optional<double> Number(const nlohmann::json& object, const std::string& path, std::string_view key,
                               bool required, const Range& range = {});
  // JSON-Schema "integer": a number without a fractional part.
  std::optional<int64_t> Integer(const nlohmann::json& object, const std::string& path, std::string_view key,
                                 bool required, const Range& range = {});
  std::optional<bool> Bool(const nlohmann::json& object, const std::string& path, std::string_view key,
                           bool required);
  std::optional<Eigen::Vector3d> Vec3(const nlohmann::json& object, const std::string& path,
                                      std::string_view key, bool required);
  // Row-major nested lists: [[m00, m01, ...], [m10, ...], ...].
  std::optional<Eigen::Matrix3d> Matrix3(const nlohmann::json& object, const std::string& path,
                                         std::string_view key, bool required);
  std::optional<Eigen::Matrix4d> Matrix4(const nlohmann::json& object, const std::string& path,
                                         std::string_view key, bool required);

  // Value-level checks (for array elements and already-fetched values).
  std::optional<double> AsNumber(const nlohmann::json& value, const std::string& path,
                                 const Range& range = {});
  std::optional<int64_t> AsInteger(const nlohmann::json& value, const std::string& path,
                                   const Range& range = {});
  std::optional<std::string> AsString(const nlohmann::json& value, const std::string& path);

 private:
  template <int N>
  std::optional<Eigen::Matrix<double, N, N>> SquareMatrix(const nlohmann::json& object,
                                                          const std::string& path, std::string_view key,
                                                          bool required);

  std::string source_;
  bool failed_ = false;
  std::string message_;
};

// JSON writing helpers: Eigen values as (nested) lists.
nlohmann::json ToJson(const Eigen::Vector3d& v);
nlohmann::json ToJson(const Eigen::Matrix3d& m);  // row-major nested lists
nlohmann::json ToJson(const Eigen::Matrix4d& m);  // row-major nested lists

// Parses a whole file as JSON: kNotFound when absent, kIo when unreadable,
// kFormat (with the parser's position) when not JSON.
Result<nlohmann::json> ReadJsonFile(const std::filesystem::path& path);
// Writes `text` to `path` through a temporary file and a rename, so that a
// reader never sees a half-written file.
Status WriteTextFileAtomically(const std::filesystem::path& path, const std::string& text);

}  // namespace fracrecon::io::json_fields
