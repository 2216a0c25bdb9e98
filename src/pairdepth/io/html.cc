#include "pairdepth/io/html.h"

#include <algorithm>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "pairdepth/util/check.h"

namespace pairdepth {

std::string ToMarkdown(const TextTable& t) {
  std::string out = "|";
  for (const std::string& h : t.header) out += " " + h + " |";
  out += "\n|";
  for (size_t i = 0; i < t.header.size(); ++i) out += i == 0 ? "---|" : "---:|";
  out += "\n";
  for (const auto& row : t.rows) {
    out += "|";
    for (const std::string& cell : row) out += " " + cell + " |";
    out += "\n";
  }
  return out;
}

std::string HtmlEscape(const std::string& text) {
  std::string out;
  for (const char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string ToHtml(const TextTable& t) {
  std::string out = "<table class=\"num\"><thead><tr>";
  for (const std::string& h : t.header) out += "<th>" + HtmlEscape(h) + "</th>";
  out += "</tr></thead><tbody>\n";
  for (const auto& row : t.rows) {
    out += "<tr>";
    for (const std::string& cell : row) out += "<td>" + HtmlEscape(cell) + "</td>";
    out += "</tr>\n";
  }
  return out + "</tbody></table>\n";
}

std::string Base64Encode(const std::string& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (static_cast<uint8_t>(bytes[i]) << 16) |
                       (static_cast<uint8_t>(bytes[i + 1]) << 8) |
                       static_cast<uint8_t>(bytes[i + 2]);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  const size_t rest = bytes.size() - i;
  if (rest > 0) {
    uint32_t v = static_cast<uint8_t>(bytes[i]) << 16;
    if (rest == 2) v |= static_cast<uint8_t>(bytes[i + 1]) << 8;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += rest == 2 ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

std::string PngDataUri(const cv::Mat& image) {
  std::vector<uchar> png;
  THROW_CHECK(cv::imencode(".png", image, png));
  return "data:image/png;base64," + Base64Encode(std::string(png.begin(), png.end()));
}

namespace {

void JsonAsHtmlTo(const Json& value, std::ostringstream& html) {
  if (value.is_object()) {
    html << "<table class=\"kv\">";
    for (const auto& [key, item] : value.items()) {
      html << "<tr><th>" << HtmlEscape(key) << "</th><td>";
      JsonAsHtmlTo(item, html);
      html << "</td></tr>";
    }
    html << "</table>";
  } else if (value.is_array()) {
    const bool scalars =
        std::all_of(value.begin(), value.end(), [](const Json& v) { return !v.is_structured(); });
    if (scalars) {
      for (size_t i = 0; i < value.size(); ++i) {
        if (i) html << ", ";
        JsonAsHtmlTo(value[i], html);
      }
    } else {
      html << "<table class=\"kv\">";
      for (size_t i = 0; i < value.size(); ++i) {
        html << "<tr><th>" << i << "</th><td>";
        JsonAsHtmlTo(value[i], html);
        html << "</td></tr>";
      }
      html << "</table>";
    }
  } else if (value.is_string()) {
    html << HtmlEscape(value.get<std::string>());
  } else {
    html << HtmlEscape(value.dump());
  }
}

}  // namespace

std::string JsonAsHtml(const Json& value) {
  std::ostringstream html;
  JsonAsHtmlTo(value, html);
  return html.str();
}

}  // namespace pairdepth
