// The page pieces: base64 as RFC 4648 says, escaping, tables in Markdown and HTML, PNG data
// URIs, and JSON as key/value tables.

#include "pairdepth/io/html.h"

#include <gtest/gtest.h>

#include <opencv2/imgcodecs.hpp>

namespace pairdepth {
namespace {

TEST(Html, Base64MatchesRfc4648) {
  // RFC 4648 section 10's test vectors.
  EXPECT_EQ(Base64Encode(""), "");
  EXPECT_EQ(Base64Encode("f"), "Zg==");
  EXPECT_EQ(Base64Encode("fo"), "Zm8=");
  EXPECT_EQ(Base64Encode("foo"), "Zm9v");
  EXPECT_EQ(Base64Encode("foob"), "Zm9vYg==");
  EXPECT_EQ(Base64Encode("foobar"), "Zm9vYmFy");
  EXPECT_EQ(Base64Encode(std::string("\xff\xfe\x00", 3)), "//4A");
}

TEST(Html, EscapesMarkupAndQuotes) {
  EXPECT_EQ(HtmlEscape("a<b> & \"c\" 'd'"), "a&lt;b&gt; &amp; &quot;c&quot; 'd'");
  EXPECT_EQ(HtmlEscape("unet:/m/ü"), "unet:/m/ü");  // UTF-8 passes through
}

TEST(Html, TablesAsMarkdownAndHtml) {
  TextTable t;
  t.header = {"method", "RMSE (mm)"};
  t.rows = {{"raw", "28.34"}, {"a<b", "1.00"}};
  EXPECT_EQ(ToMarkdown(t), "| method | RMSE (mm) |\n|---|---:|\n| raw | 28.34 |\n| a<b | 1.00 |\n");
  EXPECT_EQ(ToHtml(t),
            "<table class=\"num\"><thead><tr><th>method</th><th>RMSE (mm)</th></tr></thead>"
            "<tbody>\n<tr><td>raw</td><td>28.34</td></tr>\n<tr><td>a&lt;b</td><td>1.00</td></tr>\n"
            "</tbody></table>\n");
}

TEST(Html, PngDataUriHoldsTheImageEncoded) {
  cv::Mat image(3, 5, CV_8UC3, cv::Scalar(10, 200, 30));
  image.at<cv::Vec3b>(1, 2) = cv::Vec3b(255, 0, 7);
  const std::string uri = PngDataUri(image);
  std::vector<uchar> png;
  ASSERT_TRUE(cv::imencode(".png", image, png));
  EXPECT_EQ(uri, "data:image/png;base64," + Base64Encode(std::string(png.begin(), png.end())));
}

TEST(Html, JsonIsShownAsKeyValueTablesNotABlob) {
  const Json j = {{"seed", 2}, {"name", "a<b"}, {"sizes", {3, 4}}, {"nested", {{"k", true}}}};
  EXPECT_EQ(JsonAsHtml(j),
            "<table class=\"kv\"><tr><th>name</th><td>a&lt;b</td></tr>"
            "<tr><th>nested</th><td><table class=\"kv\"><tr><th>k</th><td>true</td></tr></table>"
            "</td></tr><tr><th>seed</th><td>2</td></tr><tr><th>sizes</th><td>3, 4</td></tr>"
            "</table>");
  // An array of objects: one row per element, numbered.
  EXPECT_EQ(JsonAsHtml(Json::array({{{"a", 1}}})),
            "<table class=\"kv\"><tr><th>0</th><td><table class=\"kv\"><tr><th>a</th><td>1</td>"
            "</tr></table></td></tr></table>");
}

}  // namespace
}  // namespace pairdepth
