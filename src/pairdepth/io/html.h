#pragma once
// Pieces of self-contained HTML and Markdown pages (the evaluation report, the demo's):
// escaping, base64 and PNG data URIs (a page references nothing outside itself), tables
// as Markdown or HTML, and JSON shown as readable key/value tables.

#include <opencv2/core.hpp>
#include <string>
#include <vector>

#include "pairdepth/util/json.h"

namespace pairdepth {

// A table as a header row and body rows of text; rendered as Markdown or HTML.
struct TextTable {
  std::vector<std::string> header;
  std::vector<std::vector<std::string>> rows;
};

// A Markdown table: the first column left-aligned, the others right-aligned (numbers).
std::string ToMarkdown(const TextTable& table);
// An HTML <table class="num"> with escaped cells.
std::string ToHtml(const TextTable& table);

// & < > " escaped for HTML text and attribute values.
std::string HtmlEscape(const std::string& text);

// Standard base64 (RFC 4648, with padding).
std::string Base64Encode(const std::string& bytes);

// The image as a "data:image/png;base64,..." URI (8-bit or 16-bit, 1, 3 or 4 channels).
std::string PngDataUri(const cv::Mat& image);

// A JSON value as readable HTML: objects and arrays of objects as key/value tables
// (<table class="kv">, nested), arrays of numbers or strings as one comma-separated line,
// strings and numbers escaped. Never a one-line JSON blob.
std::string JsonAsHtml(const Json& value);

}  // namespace pairdepth
