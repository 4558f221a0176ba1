// MIME multipart bodies as the REST adapter reads them: multipart/form-data
// (RFC 7578) for browser uploads and multipart/related (RFC 2387) for DICOMweb
// STOW-RS. The parser is strict and bounded (it faces a hostile network): a
// boundary of 1..70 RFC 2046 characters, CRLF line ends, a part-header block of
// at most `max_part_header_bytes`, at most `max_parts` parts, and a close
// delimiter; anything else is kInvalidArgument naming the problem. Parts are
// views into the body (which must outlive them); nothing is copied.
#pragma once

#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "server/core/api_error.h"

namespace fracrecon::server {

// A header value with parameters: `multipart/related; type="application/dicom"; boundary=x`
// or `form-data; name="file"; filename="a.dcm"`. The value and parameter names are
// lower-cased; parameter values are unquoted (backslash escapes resolved) and kept as sent.
struct HeaderValue {
  std::string value;
  std::map<std::string, std::string> parameters;
  std::string Parameter(const std::string& name) const {
    auto it = parameters.find(name);
    return it == parameters.end() ? std::string() : it->second;
  }
};
ApiResult<HeaderValue> ParseHeaderValue(std::string_view text);

struct MultipartPart {
  std::map<std::string, std::string> headers;  // lower-case names, values trimmed
  std::string_view body;
  std::string Header(const std::string& name) const {
    auto it = headers.find(name);
    return it == headers.end() ? std::string() : it->second;
  }
};

struct MultipartLimits {
  int max_parts = 10000;               // 1..
  size_t max_part_header_bytes = 8192;  // one part's header block
};

// The parts of `body` delimited by `boundary` (the Content-Type's boundary
// parameter). At least one part; preamble and epilogue are ignored.
ApiResult<std::vector<MultipartPart>> ParseMultipart(std::string_view body, std::string_view boundary,
                                                     const MultipartLimits& limits = {});

}  // namespace fracrecon::server
