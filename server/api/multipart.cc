#include "server/api/multipart.h"

#include <algorithm>
#include <cctype>

namespace fracrecon::server {
namespace {

bool IsTokenChar(char c) {
  // RFC 7230 tchar.
  if (std::isalnum(static_cast<unsigned char>(c))) return true;
  return std::string_view("!#$%&'*+-.^_`|~").find(c) != std::string_view::npos;
}

// RFC 2046 bchars (space allowed, but not last).
bool IsBoundaryChar(char c) {
  if (std::isalnum(static_cast<unsigned char>(c))) return true;
  return std::string_view("'()+_,-./:=? ").find(c) != std::string_view::npos;
}

std::string Lower(std::string_view text) {
  std::string out(text);
  std::transform(out.begin(), out.end(), out.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return out;
}

std::string_view Trim(std::string_view text) {
  while (!text.empty() && (text.front() == ' ' || text.front() == '\t')) text.remove_prefix(1);
  while (!text.empty() && (text.back() == ' ' || text.back() == '\t')) text.remove_suffix(1);
  return text;
}

ApiError Bad(std::string message) { return MakeApiError(ApiCode::kInvalidArgument, std::move(message)); }

ApiResult<std::map<std::string, std::string>> ParseHeaders(std::string_view block, size_t part_number) {
  std::map<std::string, std::string> headers;
  const std::string where = "multipart part " + std::to_string(part_number) + ": ";
  size_t begin = 0;
  while (begin < block.size()) {
    size_t end = block.find("\r\n", begin);
    if (end == std::string_view::npos) end = block.size();
    const std::string_view line = block.substr(begin, end - begin);
    begin = end + 2;
    if (line.empty()) return Bad(where + "empty header line");
    if (line.front() == ' ' || line.front() == '\t') return Bad(where + "folded header lines are not accepted");
    const size_t colon = line.find(':');
    if (colon == std::string_view::npos || colon == 0) return Bad(where + "malformed header line");
    const std::string_view name = line.substr(0, colon);
    if (!std::all_of(name.begin(), name.end(), IsTokenChar)) return Bad(where + "malformed header name");
    if (!headers.emplace(Lower(name), std::string(Trim(line.substr(colon + 1)))).second)
      return Bad(where + "header '" + Lower(name) + "' given twice");
  }
  return headers;
}

}  // namespace

ApiResult<HeaderValue> ParseHeaderValue(std::string_view text) {
  text = Trim(text);
  HeaderValue out;
  size_t pos = 0;
  while (pos < text.size() && text[pos] != ';') ++pos;
  const std::string_view value = Trim(text.substr(0, pos));
  if (value.empty() || !std::all_of(value.begin(), value.end(), [](char c) { return IsTokenChar(c) || c == '/'; }))
    return Bad("malformed header value '" + std::string(value.substr(0, 80)) + "'");
  out.value = Lower(value);
  while (pos < text.size()) {
    ++pos;  // ';'
    while (pos < text.size() && (text[pos] == ' ' || text[pos] == '\t')) ++pos;
    if (pos == text.size()) break;  // a trailing ';'
    const size_t name_begin = pos;
    while (pos < text.size() && IsTokenChar(text[pos])) ++pos;
    const std::string name = Lower(text.substr(name_begin, pos - name_begin));
    if (name.empty() || pos == text.size() || text[pos] != '=')
      return Bad("malformed parameter in '" + std::string(text.substr(0, 80)) + "'");
    ++pos;  // '='
    std::string parameter;
    if (pos < text.size() && text[pos] == '"') {
      ++pos;
      bool closed = false;
      while (pos < text.size()) {
        const char c = text[pos++];
        if (c == '"') {
          closed = true;
          break;
        }
        if (c == '\\') {
          if (pos == text.size()) break;
          parameter.push_back(text[pos++]);
        } else {
          parameter.push_back(c);
        }
      }
      if (!closed) return Bad("unterminated quoted parameter '" + name + "'");
    } else {
      const size_t value_begin = pos;
      while (pos < text.size() && IsTokenChar(text[pos])) ++pos;
      parameter = std::string(text.substr(value_begin, pos - value_begin));
      if (parameter.empty()) return Bad("empty parameter '" + name + "'");
    }
    while (pos < text.size() && (text[pos] == ' ' || text[pos] == '\t')) ++pos;
    if (pos < text.size() && text[pos] != ';') return Bad("malformed parameter '" + name + "'");
    if (!out.parameters.emplace(name, std::move(parameter)).second)
      return Bad("parameter '" + name + "' given twice");
  }
  return out;
}

ApiResult<std::vector<MultipartPart>> ParseMultipart(std::string_view body, std::string_view boundary,
                                                     const MultipartLimits& limits) {
  if (boundary.empty()) return Bad("multipart: the Content-Type has no boundary parameter");
  if (boundary.size() > 70 || boundary.back() == ' ' ||
      !std::all_of(boundary.begin(), boundary.end(), IsBoundaryChar)) {
    return Bad("multipart: boundary must be 1..70 characters of RFC 2046 bchars");
  }
  const std::string delimiter = "--" + std::string(boundary);
  const std::string inner_delimiter = "\r\n" + delimiter;
  size_t pos = 0;
  if (body.substr(0, delimiter.size()) != delimiter) {
    pos = body.find(inner_delimiter);
    if (pos == std::string_view::npos) return Bad("multipart: the body does not contain the boundary");
    pos += 2;
  }
  std::vector<MultipartPart> parts;
  while (true) {
    pos += delimiter.size();
    if (body.substr(pos, 2) == "--") {
      if (parts.empty()) return Bad("multipart: no parts");
      return parts;
    }
    while (pos < body.size() && (body[pos] == ' ' || body[pos] == '\t')) ++pos;
    const size_t number = parts.size() + 1;
    if (body.substr(pos, 2) != "\r\n") {
      return Bad(pos >= body.size() ? "multipart: the body ends without a close delimiter"
                                    : "multipart: boundary line " + std::to_string(number) +
                                          " is not followed by CRLF");
    }
    pos += 2;
    if (static_cast<int>(parts.size()) >= limits.max_parts)
      return Bad("multipart: more than " + std::to_string(limits.max_parts) + " parts");
    MultipartPart part;
    size_t body_begin = 0;
    if (body.substr(pos, 2) == "\r\n") {
      body_begin = pos + 2;  // no headers
    } else {
      const std::string_view window = body.substr(pos, limits.max_part_header_bytes + 4);
      const size_t end = window.find("\r\n\r\n");
      if (end == std::string_view::npos) {
        return Bad(window.size() > limits.max_part_header_bytes
                       ? "multipart part " + std::to_string(number) + ": headers larger than " +
                             std::to_string(limits.max_part_header_bytes) + " bytes"
                       : "multipart part " + std::to_string(number) + ": headers not terminated");
      }
      FRACRECON_API_ASSIGN_OR_RETURN(part.headers, ParseHeaders(window.substr(0, end), number));
      body_begin = pos + end + 4;
    }
    const size_t next = body.find(inner_delimiter, body_begin);
    if (next == std::string_view::npos)
      return Bad("multipart part " + std::to_string(number) + " is not terminated by a boundary");
    part.body = body.substr(body_begin, next - body_begin);
    parts.push_back(std::move(part));
    pos = next + 2;
  }
}

}  // namespace fracrecon::server
