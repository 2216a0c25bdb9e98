// Procedural texture images for the scene: walls with posters, whiteboards, doors and
// windows; wood, tile and carpet floors; ceilings; furniture fronts, books and screens;
// and the figure's clothes, skin and face. Everything is drawn with OpenCV in 8-bit sRGB
// and is fully determined by the TextureSpec (its seed included).

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#if defined(__linux__)
#include <sys/mman.h>
#endif

#include <opencv2/imgproc.hpp>

#include "pairdepth/sim/scene_internal.h"
#include "pairdepth/util/check.h"

namespace pairdepth {
namespace scene_internal {

double Rng::Normal() {
  // Box-Muller; 1 - Uniform() is in (0, 1], so the log is finite.
  const double u1 = 1.0 - Uniform();
  const double u2 = Uniform();
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
}

Rng Rng::Fork(uint64_t stream) const {
  Rng mixer(state_ ^ (0xD1B54A32D192ED03ull * (stream + 1)));
  mixer.Next();
  return Rng(mixer.Next());
}

// Hue in degrees, saturation and value in [0, 1] -> BGR 0-255.
cv::Scalar Hsv(double h, double s, double v) {
  h = std::fmod(std::fmod(h, 360.0) + 360.0, 360.0) / 60.0;
  const int i = static_cast<int>(h) % 6;
  const double f = h - std::floor(h);
  const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = 0, g = 0, b = 0;
  switch (i) {
    case 0:
      r = v, g = t, b = p;
      break;
    case 1:
      r = q, g = v, b = p;
      break;
    case 2:
      r = p, g = v, b = t;
      break;
    case 3:
      r = p, g = q, b = v;
      break;
    case 4:
      r = t, g = p, b = v;
      break;
    default:
      r = v, g = p, b = q;
      break;
  }
  return cv::Scalar(255 * b, 255 * g, 255 * r);
}

cv::Scalar RandomHsv(Rng* rng, double h0, double h1, double s0, double s1, double v0, double v1) {
  const double v = rng->Uniform(v0, v1);
  const double s = rng->Uniform(s0, s1);
  const double h = rng->Uniform(h0, h1);
  return Hsv(h, s, v);
}

namespace {

// Random draws: where one expression used to make several draws (the arguments of a call
// or a constructor, such as Hsv(h, s, v), Point(x, y), Rect(x, y, w, h)), they are now
// separate statements in the order GCC evaluated them (arguments right to left: value
// before hue, y before x), so the textures did not change and no longer depend on the
// compiler's order of evaluation.

// A colour of hue [h0, h1) degrees, saturation s and value [v0, v1); value drawn first.
cv::Scalar RandomHueValue(Rng* rng, double h0, double h1, double s, double v0, double v1) {
  const double v = rng->Uniform(v0, v1);
  const double h = rng->Uniform(h0, h1);
  return Hsv(h, s, v);
}

// A point with integer coordinates x in [x0, x1] and y in [y0, y1]; y drawn first.
cv::Point RandomPoint(Rng* rng, int x0, int x1, int y0, int y1) {
  const int y = rng->UniformInt(y0, y1);
  const int x = rng->UniformInt(x0, x1);
  return cv::Point(x, y);
}

using cv::Mat;
using cv::Point;
using cv::Rect;
using cv::Scalar;

constexpr double kPi = M_PI;

float SrgbToLinear(double c) {
  c = std::clamp(c, 0.0, 1.0);
  return static_cast<float>(c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4));
}

double LinearToSrgb(double l) {
  l = std::clamp(l, 0.0, 1.0);
  return l <= 0.0031308 ? 12.92 * l : 1.055 * std::pow(l, 1.0 / 2.4) - 0.055;
}

// Linear [0, 1] in 1/4095 steps -> sRGB byte.
const uint8_t* LinearToSrgbTable() {
  static const std::array<uint8_t, 4096> table = [] {
    std::array<uint8_t, 4096> t{};
    for (int i = 0; i < 4096; ++i) {
      t[i] = static_cast<uint8_t>(std::lround(255.0 * LinearToSrgb(i / 4095.0)));
    }
    return t;
  }();
  return table.data();
}

// ---- Colours -----------------------------------------------------------------------------

Scalar Scale(const Scalar& c, double k) {
  return Scalar(std::clamp(c[0] * k, 0.0, 255.0), std::clamp(c[1] * k, 0.0, 255.0),
                std::clamp(c[2] * k, 0.0, 255.0));
}

Scalar Mix(const Scalar& a, const Scalar& b, double w) {
  return Scalar(a[0] + (b[0] - a[0]) * w, a[1] + (b[1] - a[1]) * w, a[2] + (b[2] - a[2]) * w);
}

Scalar Jitter(const Scalar& c, double amount, Rng* rng) {
  const double k = 1.0 + rng->Uniform(-amount, amount);
  Scalar out;
  for (int channel = 2; channel >= 0; --channel) {  // R, G, B: see "Random draws" above
    out[channel] =
        std::clamp(c[channel] * k * (1 + rng->Uniform(-amount, amount) * 0.3), 0.0, 255.0);
  }
  return out;
}

// A vivid or muted random colour for prints, posters and book spines.
Scalar RandomColor(Rng* rng) {
  const double r = rng->Uniform();
  if (r < 0.12) return Scalar::all(rng->Uniform(10, 45));    // near black
  if (r < 0.22) return Scalar::all(rng->Uniform(215, 250));  // near white
  return RandomHsv(rng, 0, 360, 0.35, 0.95, 0.35, 0.95);
}

// ---- Noise -------------------------------------------------------------------------------

float Smooth(float f) { return f * f * (3.0f - 2.0f * f); }

// Tileable value noise in [-1, 1]: a random cells_x x cells_y grid interpolated smoothly,
// wrapping at the image border.
Mat TileNoise(int w, int h, int cells_x, int cells_y, Rng* rng) {
  cells_x = std::max(1, cells_x);
  cells_y = std::max(1, cells_y);
  std::vector<float> grid(static_cast<size_t>(cells_x) * cells_y);
  for (float& g : grid) g = static_cast<float>(rng->Uniform(-1.0, 1.0));
  std::vector<int> x0(w), x1(w);
  std::vector<float> fx(w);
  for (int x = 0; x < w; ++x) {
    const double g = static_cast<double>(x) * cells_x / w;
    const int i = static_cast<int>(std::floor(g));
    x0[x] = i % cells_x;
    x1[x] = (i + 1) % cells_x;
    fx[x] = Smooth(static_cast<float>(g - i));
  }
  Mat out(h, w, CV_32F);
  for (int y = 0; y < h; ++y) {
    const double g = static_cast<double>(y) * cells_y / h;
    const int j = static_cast<int>(std::floor(g));
    const float fy = Smooth(static_cast<float>(g - j));
    const float* r0 = &grid[static_cast<size_t>(j % cells_y) * cells_x];
    const float* r1 = &grid[static_cast<size_t>((j + 1) % cells_y) * cells_x];
    float* row = out.ptr<float>(y);
    for (int x = 0; x < w; ++x) {
      const float a = r0[x0[x]] + (r0[x1[x]] - r0[x0[x]]) * fx[x];
      const float b = r1[x0[x]] + (r1[x1[x]] - r1[x0[x]]) * fx[x];
      row[x] = a + (b - a) * fy;
    }
  }
  return out;
}

// Sum of octaves (cells doubling, amplitude times `gain`), normalised to about [-1, 1].
Mat Fractal(int w, int h, int cells_x, int cells_y, int octaves, double gain, Rng* rng) {
  Mat sum = Mat::zeros(h, w, CV_32F);
  double amplitude = 1.0, total = 0.0;
  for (int o = 0; o < octaves; ++o) {
    const int cx = std::min(cells_x << o, w), cy = std::min(cells_y << o, h);
    sum += TileNoise(w, h, cx, cy, rng) * amplitude;
    total += amplitude;
    amplitude *= gain;
  }
  return sum / total;
}

// bgr *= 1 + amount * noise.
void Modulate(Mat* bgr, const Mat& noise, double amount) {
  CV_Assert(bgr->size() == noise.size());
  for (int y = 0; y < bgr->rows; ++y) {
    cv::Vec3b* row = bgr->ptr<cv::Vec3b>(y);
    const float* n = noise.ptr<float>(y);
    for (int x = 0; x < bgr->cols; ++x) {
      const double k = 1.0 + amount * n[x];
      for (int c = 0; c < 3; ++c) row[x][c] = cv::saturate_cast<uint8_t>(row[x][c] * k);
    }
  }
}

// Modulates only inside a rectangle (noise tiled from the origin of the image).
void ModulateRect(Mat* bgr, const Mat& noise, double amount, Rect r) {
  r &= Rect(0, 0, bgr->cols, bgr->rows);
  for (int y = r.y; y < r.y + r.height; ++y) {
    cv::Vec3b* row = bgr->ptr<cv::Vec3b>(y);
    const float* n = noise.ptr<float>(y % noise.rows);
    for (int x = r.x; x < r.x + r.width; ++x) {
      const double k = 1.0 + amount * n[x % noise.cols];
      for (int c = 0; c < 3; ++c) row[x][c] = cv::saturate_cast<uint8_t>(row[x][c] * k);
    }
  }
}

// Small dots (specks of dirt, terrazzo chips, cork grains).
void Speckle(Mat* img, int count, double r_lo, double r_hi, const std::vector<Scalar>& colors,
             Rng* rng) {
  for (int i = 0; i < count; ++i) {
    const Point p = RandomPoint(rng, 0, img->cols - 1, 0, img->rows - 1);
    const int r = std::max(1, static_cast<int>(std::lround(rng->Uniform(r_lo, r_hi))));
    cv::circle(*img, p, r, colors[static_cast<size_t>(rng->UniformInt(0, colors.size() - 1))],
               cv::FILLED, cv::LINE_AA);
  }
}

// ---- Text --------------------------------------------------------------------------------

const char* const kWords[] = {
    "MEETING", "ROADMAP",  "SAFETY", "EXIT",   "WELCOME", "TEAM",     "Q3",      "GOALS",
    "DESIGN",  "REVIEW",   "SPRINT", "DEMO",   "LAB",     "DATA",     "DEPTH",   "SENSOR",
    "OPEN",    "PROJECT",  "NOTES",  "ideas",  "plan",    "budget",   "release", "tests",
    "fix",     "deadline", "launch", "coffee", "office",  "room 214", "2019",    "v2.1",
    "ALPHA",   "BETA",     "LUNCH",  "FRIDAY", "calib",   "camera",   "network", "model",
    "KEEP",    "CALM",     "THINK",  "CREATE", "WORK",    "flow",     "North",   "South",
    "east",    "west",     "PRINT",  "scan",   "export",  "import",   "42",      "17:30"};

std::string RandomWord(Rng* rng) {
  const int n = static_cast<int>(sizeof(kWords) / sizeof(kWords[0]));
  return kWords[rng->UniformInt(0, n - 1)];
}

std::string RandomLine(Rng* rng, int words) {
  std::string s;
  for (int i = 0; i < words; ++i) {
    if (i) s += ' ';
    s += RandomWord(rng);
  }
  return s;
}

int RandomFont(Rng* rng) {
  static const int fonts[] = {cv::FONT_HERSHEY_SIMPLEX, cv::FONT_HERSHEY_DUPLEX,
                              cv::FONT_HERSHEY_COMPLEX, cv::FONT_HERSHEY_TRIPLEX,
                              cv::FONT_HERSHEY_PLAIN};
  return fonts[rng->UniformInt(0, 4)];
}

// Draws text fitted into `box` (left-aligned, vertically centred).
void PutTextFit(Mat* img, const std::string& text, Rect box, const Scalar& color, int font,
                int thickness) {
  if (box.width < 4 || box.height < 4 || text.empty()) return;
  int baseline = 0;
  const cv::Size s = cv::getTextSize(text, font, 1.0, thickness, &baseline);
  const double scale =
      std::min(box.width / static_cast<double>(s.width), box.height / (s.height + baseline + 1.0));
  if (scale < 0.15) return;
  const int th = std::max(1, static_cast<int>(std::lround(thickness * std::min(scale, 3.0))));
  const Point org(box.x, box.y + static_cast<int>((box.height + s.height * scale) / 2));
  cv::putText(*img, text, org, font, scale, color, th, cv::LINE_AA);
}

// Lines of small text filling a box.
void TextBlock(Mat* img, Rect box, const Scalar& color, double line_px, Rng* rng) {
  const int font = RandomFont(rng);
  for (double y = box.y; y + line_px <= box.y + box.height; y += line_px * 1.5) {
    const int words = rng->UniformInt(1, 5);
    const int width = static_cast<int>(box.width * rng->Uniform(0.4, 1.0));
    PutTextFit(img, RandomLine(rng, words),
               Rect(box.x, static_cast<int>(y), width, static_cast<int>(line_px)), color, font, 1);
  }
}

// ---- Pieces of wall decoration -------------------------------------------------------------

void DrawShapes(Mat* img, Rect r, int count, Rng* rng) {
  for (int i = 0; i < count; ++i) {
    const Scalar c = RandomColor(rng);
    const Point p =
        RandomPoint(rng, r.x, r.x + std::max(0, r.width - 1), r.y, r.y + std::max(0, r.height - 1));
    const int size =
        std::max(2, static_cast<int>(std::min(r.width, r.height) * rng->Uniform(0.05, 0.4)));
    switch (rng->UniformInt(0, 4)) {
      case 0:
        cv::rectangle(*img, Rect(p.x - size / 2, p.y - size / 3, size, size * 2 / 3), c, cv::FILLED,
                      cv::LINE_AA);
        break;
      case 1:
        cv::circle(*img, p, size / 2, c, cv::FILLED, cv::LINE_AA);
        break;
      case 2:
        cv::line(*img, p, RandomPoint(rng, p.x - size, p.x + size, p.y - size, p.y + size), c,
                 std::max(1, size / 8), cv::LINE_AA);
        break;
      case 3: {
        // (A braced list is evaluated in order.)
        std::vector<Point> tri = {p,
                                  RandomPoint(rng, p.x - size, p.x + size, p.y - size, p.y + size),
                                  RandomPoint(rng, p.x - size, p.x + size, p.y - size, p.y + size)};
        cv::fillConvexPoly(*img, tri, c, cv::LINE_AA);
        break;
      }
      default:
        cv::circle(*img, p, size / 2, c, std::max(1, size / 10), cv::LINE_AA);
        break;
    }
  }
}

// A poster, framed picture, chart or notice inside r.
void DrawPoster(Mat* img, Rect r, Rng* rng) {
  if (r.width < 8 || r.height < 8) return;
  // Frame.
  const int frame =
      std::max(1, static_cast<int>(std::min(r.width, r.height) * rng->Uniform(0.015, 0.06)));
  const Scalar frame_color = rng->Bernoulli(0.5) ? Scalar::all(rng->Uniform(15, 60))
                                                 : Hsv(30, 0.5, rng->Uniform(0.3, 0.8));
  cv::rectangle(*img, r, frame_color, cv::FILLED);
  Rect in(r.x + frame, r.y + frame, r.width - 2 * frame, r.height - 2 * frame);
  if (rng->Bernoulli(0.4)) {  // white mat
    cv::rectangle(*img, in, Scalar::all(rng->Uniform(225, 250)), cv::FILLED);
    const int mat = std::max(1, in.width / 12);
    in = Rect(in.x + mat, in.y + mat, in.width - 2 * mat, in.height - 2 * mat);
  }
  if (in.width < 4 || in.height < 4) return;
  const Scalar bg = rng->Bernoulli(0.5) ? RandomHsv(rng, 0, 360, 0.1, 0.8, 0.5, 1.0)
                                        : Scalar::all(rng->Uniform(200, 250));
  cv::rectangle(*img, in, bg, cv::FILLED);
  const Scalar ink = (bg[0] + bg[1] + bg[2] > 380) ? Scalar::all(rng->Uniform(10, 60))
                                                   : Scalar::all(rng->Uniform(215, 250));
  switch (rng->UniformInt(0, 3)) {
    case 0:  // geometric art
      DrawShapes(img, in, rng->UniformInt(6, 22), rng);
      break;
    case 1: {  // notice: title and text
      const int title_h = std::max(4, in.height / 7);
      const int title_font = RandomFont(rng);  // the font, then the word: see "Random draws"
      const std::string title = RandomWord(rng);
      PutTextFit(img, title,
                 Rect(in.x + in.width / 12, in.y + in.height / 14, in.width * 5 / 6, title_h), ink,
                 title_font, 2);
      if (rng->Bernoulli(0.5)) {
        cv::rectangle(
            *img, Rect(in.x + in.width / 12, in.y + in.height / 4, in.width * 5 / 6, in.height / 4),
            RandomColor(rng), cv::FILLED, cv::LINE_AA);
      }
      TextBlock(img,
                Rect(in.x + in.width / 12, in.y + in.height * 9 / 16, in.width * 5 / 6,
                     in.height * 6 / 16),
                ink, std::max(3.0, in.height / 22.0), rng);
      break;
    }
    case 2: {  // chart
      const Rect plot(in.x + in.width / 8, in.y + in.height / 5, in.width * 3 / 4,
                      in.height * 3 / 5);
      const int title_font = RandomFont(rng);  // the font, then the words
      const std::string title = RandomLine(rng, 2);
      PutTextFit(img, title,
                 Rect(in.x + in.width / 8, in.y + in.height / 20, in.width * 3 / 4, in.height / 9),
                 ink, title_font, 2);
      cv::line(*img, plot.tl(), Point(plot.x, plot.y + plot.height), ink, 2, cv::LINE_AA);
      cv::line(*img, Point(plot.x, plot.y + plot.height), plot.br(), ink, 2, cv::LINE_AA);
      const int bars = rng->UniformInt(3, 9);
      if (rng->Bernoulli(0.6)) {
        for (int b = 0; b < bars; ++b) {
          const int bw = plot.width / (bars * 2);
          const int bh = static_cast<int>(plot.height * rng->Uniform(0.1, 0.95));
          cv::rectangle(*img, Rect(plot.x + bw / 2 + b * 2 * bw, plot.y + plot.height - bh, bw, bh),
                        RandomColor(rng), cv::FILLED);
        }
      } else {
        std::vector<Point> pts;
        for (int b = 0; b <= bars * 2; ++b) {
          pts.emplace_back(plot.x + plot.width * b / (bars * 2),
                           plot.y + static_cast<int>(plot.height * rng->Uniform(0.05, 0.95)));
        }
        cv::polylines(*img, pts, false, RandomColor(rng), std::max(2, plot.width / 60),
                      cv::LINE_AA);
      }
      break;
    }
    default: {  // "photo": sky, hills, sun
      const Scalar sky = RandomHsv(rng, 190, 230, 0.2, 0.6, 0.7, 1);
      cv::rectangle(*img, in, sky, cv::FILLED);
      const Scalar sun = Hsv(rng->Uniform(30, 55), 0.6, 1.0);  // the colour, then the place
      const Point sun_centre(in.x + rng->UniformInt(0, in.width), in.y + in.height / 4);
      cv::circle(*img, sun_centre, std::max(2, in.width / 10), sun, cv::FILLED, cv::LINE_AA);
      for (int layer = 0; layer < 3; ++layer) {
        std::vector<Point> hill;
        hill.emplace_back(in.x, in.y + in.height);
        const int n = rng->UniformInt(3, 8);
        for (int k = 0; k <= n; ++k) {
          hill.emplace_back(in.x + in.width * k / n,
                            in.y + static_cast<int>(in.height * rng->Uniform(0.35, 0.75) +
                                                    layer * in.height * 0.08));
        }
        hill.emplace_back(in.x + in.width, in.y + in.height);
        const double saturation = rng->Uniform(0.3, 0.7);  // saturation, then hue
        const double hue = rng->Uniform(80, 140);
        cv::fillPoly(*img, std::vector<std::vector<Point>>{hill},
                     Hsv(hue, saturation, 0.25 + 0.2 * layer), cv::LINE_AA);
      }
      break;
    }
  }
}

void DrawWhiteboard(Mat* img, Rect r, Rng* rng) {
  cv::rectangle(*img, r, Scalar::all(175), cv::FILLED);
  const int frame = std::max(2, r.height / 40);
  const Rect in(r.x + frame, r.y + frame, r.width - 2 * frame, r.height - 2 * frame);
  cv::rectangle(*img, in, Scalar(242, 244, 244), cv::FILLED);
  // Tray.
  cv::rectangle(*img, Rect(r.x + r.width / 10, r.y + r.height, r.width * 8 / 10, frame * 2),
                Scalar::all(150), cv::FILLED);
  const Scalar markers[] = {Scalar(40, 30, 20), Scalar(150, 60, 20), Scalar(40, 40, 190),
                            Scalar(60, 130, 30)};
  const int blocks = rng->UniformInt(3, 9);
  for (int b = 0; b < blocks; ++b) {
    const Scalar ink = markers[rng->UniformInt(0, 3)];
    const int bw = static_cast<int>(in.width * rng->Uniform(0.15, 0.4));
    const int bh = static_cast<int>(in.height * rng->Uniform(0.12, 0.35));
    const Rect box(RandomPoint(rng, in.x, in.x + std::max(0, in.width - bw), in.y,
                               in.y + std::max(0, in.height - bh)),
                   cv::Size(bw, bh));
    switch (rng->UniformInt(0, 3)) {
      case 0:  // handwriting
        for (int line = 0; line * bh / 4 < bh; ++line) {
          PutTextFit(img, RandomLine(rng, rng->UniformInt(1, 3)),
                     Rect(box.x, box.y + line * bh / 4, bw, bh / 5), ink,
                     cv::FONT_HERSHEY_SCRIPT_SIMPLEX, 1);
        }
        break;
      case 1: {  // box diagram with arrows
        const int n = rng->UniformInt(2, 4);
        for (int k = 0; k < n; ++k) {
          const Rect cell(box.x + k * bw / n, box.y + bh / 3, bw / n * 2 / 3, bh / 3);
          cv::rectangle(*img, cell, ink, 2, cv::LINE_AA);
          PutTextFit(img, RandomWord(rng),
                     Rect(cell.x + 2, cell.y + 2, cell.width - 4, cell.height - 4), ink,
                     cv::FONT_HERSHEY_SCRIPT_SIMPLEX, 1);
          if (k + 1 < n) {
            cv::arrowedLine(*img, Point(cell.x + cell.width, cell.y + cell.height / 2),
                            Point(box.x + (k + 1) * bw / n, cell.y + cell.height / 2), ink, 2,
                            cv::LINE_AA, 0, 0.3);
          }
        }
        break;
      }
      case 2: {  // scribbled curve / plot
        std::vector<Point> pts;
        double y = box.y + bh / 2.0;
        for (int k = 0; k < 30; ++k) {
          y = std::clamp(y + rng->Uniform(-bh / 6.0, bh / 6.0), static_cast<double>(box.y),
                         static_cast<double>(box.y + bh));
          pts.emplace_back(box.x + bw * k / 29, static_cast<int>(y));
        }
        cv::polylines(*img, pts, false, ink, 2, cv::LINE_AA);
        cv::line(*img, Point(box.x, box.y + bh), Point(box.x + bw, box.y + bh), ink, 2,
                 cv::LINE_AA);
        cv::line(*img, Point(box.x, box.y), Point(box.x, box.y + bh), ink, 2, cv::LINE_AA);
        break;
      }
      default:  // formula-ish text
      {
        const int constant = rng->UniformInt(2, 99);  // the number, then the word
        const std::string word = RandomWord(rng);
        PutTextFit(img, "f(x) = " + word + " + " + std::to_string(constant), box, ink,
                   cv::FONT_HERSHEY_SCRIPT_SIMPLEX, 1);
      } break;
    }
  }
}

void DrawPinboard(Mat* img, Rect r, Rng* rng) {
  cv::rectangle(*img, r, Scalar(60, 95, 140), cv::FILLED);
  const int frame = std::max(2, r.height / 30);
  const Rect in(r.x + frame, r.y + frame, r.width - 2 * frame, r.height - 2 * frame);
  cv::rectangle(*img, in, Scalar(95, 140, 185), cv::FILLED);
  const Rect cork = in & Rect(0, 0, img->cols, img->rows);
  if (cork.width < 2 || cork.height < 2) return;
  Mat roi = (*img)(cork);
  Speckle(&roi, cork.area() / 12, 0.5, 1.5, {Scalar(60, 100, 140), Scalar(120, 165, 205)}, rng);
  const int notes = rng->UniformInt(5, 14);
  const Scalar paper[] = {Scalar(140, 240, 250), Scalar(200, 180, 250), Scalar(250, 220, 170),
                          Scalar(245, 245, 245), Scalar(170, 250, 190)};
  for (int k = 0; k < notes; ++k) {
    const int w = static_cast<int>(in.width * rng->Uniform(0.12, 0.28));
    const int h = static_cast<int>(w * rng->Uniform(0.7, 1.4));
    const Rect note(RandomPoint(rng, in.x, in.x + std::max(0, in.width - w), in.y,
                                in.y + std::max(0, in.height - h)),
                    cv::Size(w, h));
    cv::rectangle(*img, note, paper[rng->UniformInt(0, 4)], cv::FILLED);
    TextBlock(img, Rect(note.x + w / 10, note.y + h / 6, w * 8 / 10, h * 2 / 3),
              Scalar::all(rng->Uniform(20, 80)), std::max(3.0, h / 7.0), rng);
    cv::circle(*img, Point(note.x + w / 2, note.y + std::max(2, h / 12)), std::max(1, w / 16),
               RandomColor(rng), cv::FILLED, cv::LINE_AA);
  }
}

void DrawClock(Mat* img, Point c, int radius, Rng* rng) {
  cv::circle(*img, c, radius, Scalar::all(30), cv::FILLED, cv::LINE_AA);
  cv::circle(*img, c, radius * 9 / 10, Scalar::all(245), cv::FILLED, cv::LINE_AA);
  for (int k = 0; k < 12; ++k) {
    const double a = k * kPi / 6;
    const Point p0(c.x + static_cast<int>(radius * 0.72 * std::sin(a)),
                   c.y - static_cast<int>(radius * 0.72 * std::cos(a)));
    const Point p1(c.x + static_cast<int>(radius * 0.85 * std::sin(a)),
                   c.y - static_cast<int>(radius * 0.85 * std::cos(a)));
    cv::line(*img, p0, p1, Scalar::all(20), std::max(1, radius / 20), cv::LINE_AA);
  }
  const double hour = rng->Uniform(0, 2 * kPi), minute = rng->Uniform(0, 2 * kPi);
  cv::line(*img, c,
           Point(c.x + static_cast<int>(radius * 0.45 * std::sin(hour)),
                 c.y - static_cast<int>(radius * 0.45 * std::cos(hour))),
           Scalar::all(20), std::max(1, radius / 12), cv::LINE_AA);
  cv::line(*img, c,
           Point(c.x + static_cast<int>(radius * 0.7 * std::sin(minute)),
                 c.y - static_cast<int>(radius * 0.7 * std::cos(minute))),
           Scalar::all(20), std::max(1, radius / 18), cv::LINE_AA);
}

void DrawDoor(Mat* img, Rect r, Rng* rng) {
  const int frame = std::max(2, r.width / 16);
  const Scalar frame_color = rng->Bernoulli(0.5) ? Scalar::all(rng->Uniform(200, 240))
                                                 : Scalar::all(rng->Uniform(60, 110));
  cv::rectangle(*img, r, frame_color, cv::FILLED);
  const Rect leaf(r.x + frame, r.y + frame, r.width - 2 * frame, r.height - frame);
  const bool wooden = rng->Bernoulli(0.5);
  const Scalar leaf_color = wooden ? RandomHsv(rng, 20, 35, 0.4, 0.7, 0.35, 0.75)
                                   : RandomHsv(rng, 0, 360, 0.0, 0.4, 0.4, 0.9);
  cv::rectangle(*img, leaf, leaf_color, cv::FILLED);
  if (wooden) {
    const Mat grain = Fractal(img->cols, img->rows, 2, 40, 3, 0.5, rng);
    ModulateRect(img, grain, 0.18, leaf);
  }
  // Panels.
  if (rng->Bernoulli(0.6)) {
    const int m = leaf.width / 8;
    cv::rectangle(*img, Rect(leaf.x + m, leaf.y + m, leaf.width - 2 * m, leaf.height / 2 - m),
                  Scale(leaf_color, 0.8), std::max(1, m / 4), cv::LINE_AA);
    cv::rectangle(*img,
                  Rect(leaf.x + m, leaf.y + leaf.height / 2 + m / 2, leaf.width - 2 * m,
                       leaf.height / 2 - 2 * m),
                  Scale(leaf_color, 0.8), std::max(1, m / 4), cv::LINE_AA);
  } else if (rng->Bernoulli(0.5)) {  // glass strip
    cv::rectangle(*img,
                  Rect(leaf.x + leaf.width / 3, leaf.y + leaf.height / 10, leaf.width / 6,
                       leaf.height * 5 / 10),
                  Scalar(200, 190, 170), cv::FILLED);
  }
  // Handle and sign.
  const bool left_hinge = rng->Bernoulli(0.5);
  const int hx = left_hinge ? leaf.x + leaf.width * 85 / 100 : leaf.x + leaf.width * 15 / 100;
  const int hy = leaf.y + leaf.height * 50 / 100;
  cv::circle(*img, Point(hx, hy), std::max(2, leaf.width / 22), Scalar::all(190), cv::FILLED,
             cv::LINE_AA);
  cv::rectangle(*img,
                Rect(left_hinge ? hx - leaf.width / 7 : hx, hy - leaf.width / 60, leaf.width / 7,
                     std::max(2, leaf.width / 30)),
                Scalar::all(210), cv::FILLED, cv::LINE_AA);
  if (rng->Bernoulli(0.7)) {
    const Rect sign(leaf.x + leaf.width / 4, leaf.y + leaf.height / 5, leaf.width / 2,
                    leaf.width / 6);
    cv::rectangle(*img, sign, RandomColor(rng), cv::FILLED);
    PutTextFit(img, RandomWord(rng),
               Rect(sign.x + sign.width / 10, sign.y + 2, sign.width * 8 / 10, sign.height - 4),
               Scalar::all(250), cv::FONT_HERSHEY_DUPLEX, 1);
  }
}

void DrawWindow(Mat* img, Rect r, Rng* rng) {
  const int frame = std::max(2, r.width / 25);
  cv::rectangle(*img, r, Scalar::all(rng->Uniform(200, 240)), cv::FILLED);
  const Rect glass = Rect(r.x + frame, r.y + frame, r.width - 2 * frame, r.height - 2 * frame) &
                     Rect(0, 0, img->cols, img->rows);
  if (glass.width < 4 || glass.height < 4) return;
  // Sky with clouds, a far skyline.
  Mat roi = (*img)(glass);
  const Mat clouds = Fractal(roi.cols, roi.rows, 3, 2, 4, 0.55, rng);
  for (int y = 0; y < roi.rows; ++y) {
    cv::Vec3b* row = roi.ptr<cv::Vec3b>(y);
    const float* n = clouds.ptr<float>(y);
    for (int x = 0; x < roi.cols; ++x) {
      const double c = std::clamp(0.5 + 0.8 * n[x], 0.0, 1.0);
      row[x] = cv::Vec3b(static_cast<uint8_t>(235 + 15 * c), static_cast<uint8_t>(215 + 35 * c),
                         static_cast<uint8_t>(185 + 65 * c));
    }
  }
  int x = 0;
  while (x < glass.width) {
    const int w = std::max(2, static_cast<int>(glass.width * rng->Uniform(0.05, 0.2)));
    const int h = static_cast<int>(glass.height * rng->Uniform(0.1, 0.55));
    const Scalar c = RandomHsv(rng, 190, 230, 0.05, 0.25, 0.45, 0.8);
    cv::rectangle(roi, Rect(x, glass.height - h, w, h), c, cv::FILLED);
    for (int wy = glass.height - h + 3; wy < glass.height - 2; wy += 6) {
      for (int wx = x + 2; wx < x + w - 2; wx += 5) {
        cv::rectangle(roi, Rect(wx, wy, 2, 3), Scale(c, rng->Uniform(0.6, 1.3)), cv::FILLED);
      }
    }
    x += w;
  }
  // Mullions and blinds.
  const int bars = rng->UniformInt(1, 3);
  for (int b = 1; b <= bars; ++b) {
    const int bx = glass.x + glass.width * b / (bars + 1);
    cv::rectangle(*img, Rect(bx - frame / 2, glass.y, frame, glass.height), Scalar::all(225),
                  cv::FILLED);
  }
  cv::rectangle(*img, Rect(glass.x, glass.y + glass.height / 3, glass.width, frame),
                Scalar::all(225), cv::FILLED);
  if (rng->Bernoulli(0.5)) {
    const int down = static_cast<int>(glass.height * rng->Uniform(0.2, 0.7));
    const Scalar blind = Scalar::all(rng->Uniform(200, 235));
    for (int y = glass.y; y < glass.y + down; y += 4) {
      cv::rectangle(*img, Rect(glass.x, y, glass.width, 3), blind, cv::FILLED);
    }
  }
}

void DrawOutlet(Mat* img, Point c, int size, Rng* rng) {
  const Scalar plate = Scalar::all(rng->Uniform(215, 245));
  cv::rectangle(*img, Rect(c.x - size / 2, c.y - size / 2, size, size), Scale(plate, 0.75), 1,
                cv::LINE_AA);
  cv::rectangle(*img, Rect(c.x - size / 2 + 1, c.y - size / 2 + 1, size - 2, size - 2), plate,
                cv::FILLED);
  cv::circle(*img, Point(c.x - size / 6, c.y), std::max(1, size / 12), Scalar::all(60), cv::FILLED,
             cv::LINE_AA);
  cv::circle(*img, Point(c.x + size / 6, c.y), std::max(1, size / 12), Scalar::all(60), cv::FILLED,
             cv::LINE_AA);
}

// One wall: length x height metres, drawn at square texels, then resized to out_w x out_h.
Mat DrawWallStrip(double length_m, double height_m, int out_w, int out_h, const Scalar& paint,
                  Rng* rng) {
  const double texel = height_m / out_h;
  const int w = std::max(16, static_cast<int>(std::lround(length_m / texel)));
  const int h = out_h;
  Mat img(h, w, CV_8UC3, paint);
  auto px = [&](double m) { return static_cast<int>(std::lround(m / texel)); };
  auto row = [&](double y_m) { return static_cast<int>(std::lround((height_m - y_m) / texel)); };
  // Plaster: blotches and a faint roller texture.
  Modulate(&img, Fractal(w, h, std::max(1, w / 96), std::max(1, h / 96), 4, 0.5, rng), 0.06);
  // Items along the wall.
  bool door = false, window = false;
  double x = rng->Uniform(0.15, 0.7);
  while (x < length_m - 0.35) {
    const double r = rng->Uniform();
    double width = 0.0;
    if (r < 0.14 && !door) {
      width = rng->Uniform(0.88, 1.0);
      if (x + width > length_m - 0.1) break;
      const double top = std::min(2.05, height_m - 0.15);
      DrawDoor(&img, Rect(px(x), row(top), px(width), row(0) - row(top)), rng);
      DrawOutlet(&img, Point(px(x + width + 0.15), row(1.05)), px(0.08), rng);
      door = true;
    } else if (r < 0.26 && !window) {
      width = rng->Uniform(0.9, 1.7);
      if (x + width > length_m - 0.1) break;
      const double top = std::min(2.25, height_m - 0.2);
      DrawWindow(&img, Rect(px(x), row(top), px(width), row(0.9) - row(top)), rng);
      window = true;
    } else if (r < 0.42) {
      width = rng->Uniform(1.1, 2.0);
      if (x + width > length_m - 0.1) width = length_m - 0.1 - x;
      if (width < 0.6) break;
      const double top = std::min(2.0, height_m - 0.25);
      DrawWhiteboard(&img, Rect(px(x), row(top), px(width), row(0.95) - row(top)), rng);
    } else if (r < 0.52) {
      width = rng->Uniform(0.7, 1.2);
      if (x + width > length_m - 0.1) break;
      const double h_m = rng->Uniform(0.55, 0.9);
      const double c = std::min(1.5, height_m - 0.3 - h_m / 2);
      DrawPinboard(&img, Rect(px(x), row(c + h_m / 2), px(width), px(h_m)), rng);
    } else if (r < 0.58) {
      width = 0.36;
      DrawClock(&img, Point(px(x + 0.18), row(std::min(2.1, height_m - 0.35))), px(0.16), rng);
    } else if (r < 0.68) {  // a group of small frames
      const int cols = rng->UniformInt(2, 3), rows = rng->UniformInt(1, 2);
      const double s = rng->Uniform(0.25, 0.4);
      width = cols * (s + 0.06);
      if (x + width > length_m - 0.1) break;
      const double top = std::min(1.45 + rows * (s * 1.2 + 0.06) / 2, height_m - 0.2);
      for (int i = 0; i < cols; ++i) {
        for (int j = 0; j < rows; ++j) {
          DrawPoster(
              &img,
              Rect(px(x + i * (s + 0.06)), row(top - j * (s * 1.2 + 0.06)), px(s), px(s * 1.2)),
              rng);
        }
      }
    } else {
      width = rng->Uniform(0.4, 0.95);
      if (x + width > length_m - 0.1) break;
      const double h_m = width * rng->Uniform(1.1, 1.5);
      const double c = std::min(rng->Uniform(1.35, 1.65), height_m - 0.2 - h_m / 2);
      DrawPoster(&img, Rect(px(x), row(c + h_m / 2), px(width), px(h_m)), rng);
    }
    x += width + rng->Uniform(0.2, 0.9);
  }
  // Power outlets and a cable duct.
  const int outlets = rng->UniformInt(1, 4);
  for (int k = 0; k < outlets; ++k) {
    DrawOutlet(&img, Point(px(rng->Uniform(0.2, length_m - 0.2)), row(0.3)), px(0.08), rng);
  }
  // Skirting board.
  const double skirt = rng->Uniform(0.06, 0.12);
  const Scalar skirt_color = rng->Bernoulli(0.5) ? Scalar::all(rng->Uniform(210, 245))
                                                 : RandomHueValue(rng, 20, 35, 0.5, 0.3, 0.6);
  cv::rectangle(img, Rect(0, row(skirt), w, h - row(skirt)), skirt_color, cv::FILLED);
  cv::line(img, Point(0, row(skirt)), Point(w, row(skirt)), Scale(skirt_color, 0.7), 2);
  Mat out;
  cv::resize(img, out, cv::Size(out_w, out_h), 0, 0, w > out_w ? cv::INTER_AREA : cv::INTER_LINEAR);
  // Fine grain at the final texel size.
  Modulate(&out, Fractal(out_w, out_h, out_w / 8, out_h / 8, 3, 0.6, rng), 0.04);
  return out;
}

Mat DrawWalls(const TextureSpec& spec, Rng* rng) {
  const int size = spec.size;
  Mat out(size, size, CV_8UC3);
  DrawWallStrip(spec.a, spec.c, size, size / 2, spec.color, rng).copyTo(out.rowRange(0, size / 2));
  DrawWallStrip(spec.b, spec.c, size, size - size / 2, spec.color2, rng)
      .copyTo(out.rowRange(size / 2, size));
  return out;
}

// ---- Floors, ceiling, furniture ---------------------------------------------------------

Mat DrawFloor(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const double texel = spec.a;
  const double extent = n * texel;
  Mat img(n, n, CV_8UC3);
  const int kind = rng->UniformInt(0, 3);
  if (kind == 0) {  // wooden planks along x
    const int across = std::max(2, static_cast<int>(std::lround(extent / rng->Uniform(0.12, 0.2))));
    const int along = std::max(1, static_cast<int>(std::lround(extent / rng->Uniform(0.9, 1.6))));
    const Scalar base = RandomHsv(rng, 18, 36, 0.35, 0.65, 0.35, 0.8);
    const Mat grain = Fractal(n, n, 3, n / 12, 4, 0.55, rng);
    const Mat rings = Fractal(n, n, 2, 16, 2, 0.5, rng);
    for (int j = 0; j < across; ++j) {
      const int y0 = j * n / across, y1 = (j + 1) * n / across;
      const int offset = rng->UniformInt(0, n - 1);
      for (int i = 0; i < along; ++i) {
        const Scalar c = Jitter(base, 0.14, rng);
        const int x0 = (offset + i * n / along) % n;
        // Plank i spans [i n / along, (i + 1) n / along): together they cover the row.
        // (n / along each left n % along texels a row unpainted when along did not divide
        // n: uninitialised memory, so later takes differed from run to run; issue 24.)
        const int len = (i + 1) * n / along - i * n / along;
        for (int y = y0; y < y1; ++y) {
          cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
          const float* g = grain.ptr<float>(y);
          const float* rr = rings.ptr<float>(y);
          for (int k = 0; k < len; ++k) {
            const int x = (x0 + k) % n;
            const double ring = 0.5 + 0.5 * std::sin(30.0 * rr[x] + y * 0.9);
            const double m = 1.0 + 0.16 * g[x] - 0.1 * ring * ring;
            const bool gap = (y == y0) || (k == 0);
            for (int ch = 0; ch < 3; ++ch) {
              row[x][ch] = cv::saturate_cast<uint8_t>(gap ? c[ch] * 0.45 : c[ch] * m);
            }
          }
        }
      }
    }
    // A few knots.
    const int knots = rng->UniformInt(n / 256, n / 64 + 1);
    for (int k = 0; k < knots; ++k) {
      const Point p = RandomPoint(rng, 0, n - 1, 0, n - 1);
      const int knot_h = rng->UniformInt(2, 4);  // height, then width
      const int knot_w = rng->UniformInt(3, 8);
      cv::ellipse(img, p, cv::Size(knot_w, knot_h), 0, 0, 360, Scale(base, 0.55), cv::FILLED,
                  cv::LINE_AA);
    }
  } else if (kind == 1 || kind == 2) {  // ceramic tiles or carpet tiles
    const bool carpet = kind == 2;
    const double tile_m = carpet ? 0.5 : rng->Uniform(0.3, 0.6);
    const int count = std::max(1, static_cast<int>(std::lround(extent / tile_m)));
    const Scalar base = carpet ? RandomHsv(rng, 0, 360, 0.05, 0.35, 0.25, 0.55)
                               : RandomHsv(rng, 0, 60, 0.0, 0.25, 0.5, 0.92);
    const Scalar grout = carpet ? Scale(base, 0.8) : Scalar::all(rng->Uniform(90, 200));
    const Mat fine =
        carpet ? Fractal(n, n, n / 4, n / 4, 2, 0.5, rng) : Fractal(n, n, 8, 8, 5, 0.55, rng);
    const Mat stripes = Fractal(n, n, n / 32, 2, 2, 0.5, rng);
    for (int j = 0; j < count; ++j) {
      for (int i = 0; i < count; ++i) {
        const Scalar c = Jitter(base, carpet ? 0.08 : 0.05, rng);
        const int x0 = i * n / count, x1 = (i + 1) * n / count;
        const int y0 = j * n / count, y1 = (j + 1) * n / count;
        const bool turned = ((i + j) % 2) == 1;
        for (int y = y0; y < y1; ++y) {
          cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
          const float* f = fine.ptr<float>(y);
          for (int x = x0; x < x1; ++x) {
            const bool edge = !carpet && (y - y0 < 2 || x - x0 < 2);
            const double s =
                carpet ? 0.08 * stripes.at<float>(turned ? x : y, turned ? y : x) : 0.0;
            const double m = 1.0 + (carpet ? 0.22 : 0.1) * f[x] + s;
            for (int ch = 0; ch < 3; ++ch) {
              row[x][ch] = cv::saturate_cast<uint8_t>(edge ? grout[ch] : c[ch] * m);
            }
          }
        }
      }
    }
    if (!carpet) {
      Speckle(&img, n * n / 400, 0.6, 1.6, {Scale(base, 0.6), Scale(base, 1.2)}, rng);
    }
  } else {  // speckled vinyl
    const Scalar base = RandomHsv(rng, 0, 360, 0.05, 0.3, 0.4, 0.8);
    img.setTo(base);
    Modulate(&img, Fractal(n, n, 6, 6, 5, 0.6, rng), 0.12);
    Speckle(&img, n * n / 60, 0.5, 1.8,
            {Scale(base, 0.5), Scale(base, 1.3), RandomColor(rng), Scalar::all(240)}, rng);
  }
  // Dirt and wear.
  Modulate(&img, Fractal(n, n, 4, 4, 3, 0.5, rng), 0.07);
  return img;
}

Mat DrawCeiling(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const double extent = n * spec.a;
  const Scalar base = Scalar::all(rng->Uniform(215, 240));
  Mat img(n, n, CV_8UC3, base);
  Modulate(&img, Fractal(n, n, n / 16, n / 16, 2, 0.5, rng), 0.06);
  Speckle(&img, n * n / 90, 0.5, 1.2, {Scale(base, 0.75), Scale(base, 0.85)}, rng);
  const int count = std::max(1, static_cast<int>(std::lround(extent / 0.6)));
  const Scalar grid = Scalar::all(rng->Uniform(150, 200));
  for (int k = 0; k < count; ++k) {
    const int p = k * n / count;
    cv::rectangle(img, Rect(p, 0, 2, n), grid, cv::FILLED);
    cv::rectangle(img, Rect(0, p, n, 2), grid, cv::FILLED);
  }
  // Light panels and vents in a few cells.
  const int panels = rng->UniformInt(1, std::max(1, count * count / 8));
  for (int k = 0; k < panels; ++k) {
    const int i = rng->UniformInt(0, count - 1), j = rng->UniformInt(0, count - 1);
    const Rect cell(i * n / count + 4, j * n / count + 4, n / count - 8, n / count - 8);
    if (rng->Bernoulli(0.7)) {
      cv::rectangle(img, cell, Scalar::all(252), cv::FILLED);
      for (int s = 1; s < 4; ++s) {
        cv::line(img, Point(cell.x, cell.y + cell.height * s / 4),
                 Point(cell.x + cell.width, cell.y + cell.height * s / 4), Scalar::all(210), 1);
      }
    } else {
      for (int s = 0; s < cell.height; s += 5) {
        cv::rectangle(img, Rect(cell.x, cell.y + s, cell.width, 2), Scalar::all(150), cv::FILLED);
      }
    }
  }
  return img;
}

Mat DrawWood(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const Scalar base = spec.color;
  Mat img(n, n, CV_8UC3);
  const Mat grain = Fractal(n, n, 2, n / 16, 4, 0.55, rng);
  const Mat warp = Fractal(n, n, 2, 6, 3, 0.5, rng);
  for (int y = 0; y < n; ++y) {
    cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
    const float* g = grain.ptr<float>(y);
    const float* w = warp.ptr<float>(y);
    for (int x = 0; x < n; ++x) {
      const double ring = 0.5 + 0.5 * std::sin(2.0 * kPi * (y * 24.0 / n + 3.0 * w[x]));
      const double m = 1.0 + 0.12 * g[x] - 0.16 * std::pow(ring, 6.0);
      for (int ch = 0; ch < 3; ++ch) row[x][ch] = cv::saturate_cast<uint8_t>(base[ch] * m);
    }
  }
  return img;
}

Mat DrawMetal(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  Mat img(n, n, CV_8UC3, spec.color);
  Modulate(&img, Fractal(n, n, 1, n / 4, 2, 0.5, rng), 0.05);
  Modulate(&img, Fractal(n, n, 4, 4, 3, 0.5, rng), 0.05);
  return img;
}

Mat DrawBooks(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const double texel = spec.a;  // along the shelf
  const Scalar back = Scalar::all(rng->Uniform(20, 45));
  Mat img(n, n, CV_8UC3, back);
  int x = 0;
  while (x < n) {
    if (rng->Bernoulli(0.06)) {  // a gap or a box file
      const int w = static_cast<int>(rng->Uniform(0.04, 0.12) / texel);
      if (rng->Bernoulli(0.5)) {
        const Scalar c = RandomColor(rng);
        cv::rectangle(img, Rect(x, n / 6, std::min(w, n - x), n - n / 6), c, cv::FILLED);
        cv::rectangle(img, Rect(x + w / 4, n / 3, w / 2, n / 5), Scalar::all(235), cv::FILLED);
      }
      x += w;
      continue;
    }
    const int w = std::max(2, static_cast<int>(rng->Uniform(0.018, 0.055) / texel));
    const int h = static_cast<int>(n * rng->Uniform(0.62, 0.97));
    const Scalar c = Jitter(RandomColor(rng), 0.15, rng);
    const Rect spine(x, n - h, std::min(w, n - x), h);
    cv::rectangle(img, spine, c, cv::FILLED);
    cv::line(img, Point(x, n - h), Point(x, n - 1), Scale(c, 0.55), 1);
    // Bands and a title block.
    const Scalar deco = rng->Bernoulli(0.5) ? Scalar(60, 190, 220) : Scalar::all(235);
    if (rng->Bernoulli(0.6)) {
      cv::rectangle(img, Rect(x, n - h + h / 10, spine.width, std::max(1, h / 30)), deco,
                    cv::FILLED);
      cv::rectangle(img, Rect(x, n - h / 8, spine.width, std::max(1, h / 30)), deco, cv::FILLED);
    }
    if (rng->Bernoulli(0.7) && spine.width > 3) {
      const int th = h * 4 / 10;
      for (int ty = n - h + h / 4; ty < n - h + h / 4 + th; ty += std::max(3, spine.width)) {
        cv::rectangle(img,
                      Rect(x + spine.width / 4, ty, std::max(1, spine.width / 2),
                           std::max(1, spine.width * 2 / 3)),
                      Scale(deco, 0.9), cv::FILLED);
      }
    }
    x += w;
  }
  Modulate(&img, Fractal(n, n, n / 16, n / 16, 2, 0.5, rng), 0.06);
  return img;
}

Mat DrawScreen(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const int w = n, h = n * 10 / 16;  // drawn at 16:10, stretched onto the square texture
  Mat img(h, w, CV_8UC3, Scalar::all(18));
  const int bezel = std::max(2, w / 40);
  const Rect screen(bezel, bezel, w - 2 * bezel, h - 2 * bezel);
  const Scalar desk = RandomHsv(rng, 180, 260, 0.3, 0.8, 0.3, 0.7);
  cv::rectangle(img, screen, desk, cv::FILLED);
  Mat roi = img(screen);
  Modulate(&roi, Fractal(roi.cols, roi.rows, 3, 2, 3, 0.5, rng), 0.25);
  const int windows = rng->UniformInt(1, 4);
  for (int k = 0; k < windows; ++k) {
    const int ww = static_cast<int>(screen.width * rng->Uniform(0.35, 0.7));
    const int wh = static_cast<int>(screen.height * rng->Uniform(0.35, 0.75));
    const Rect win(RandomPoint(rng, screen.x, screen.x + screen.width - ww, screen.y,
                               screen.y + screen.height - wh - screen.height / 14),
                   cv::Size(ww, wh));
    const bool dark = rng->Bernoulli(0.4);
    cv::rectangle(img, win, dark ? Scalar::all(35) : Scalar::all(245), cv::FILLED);
    const int bar = std::max(3, wh / 12);
    cv::rectangle(img, Rect(win.x, win.y, win.width, bar), RandomColor(rng), cv::FILLED);
    const double line = std::max(3.0, wh / 18.0);
    if (dark) {  // code
      for (double y = win.y + bar + line; y + line < win.y + wh; y += line * 1.4) {
        const int indent = rng->UniformInt(0, 3) * win.width / 16;
        // The colour, the width, then the words: see "Random draws" above.
        const Scalar color = Hsv(rng->Uniform(0, 360), 0.5, 0.95);
        const Rect box(win.x + win.width / 20 + indent, static_cast<int>(y),
                       static_cast<int>(win.width * rng->Uniform(0.2, 0.7)),
                       static_cast<int>(line));
        const int words = rng->UniformInt(1, 4);
        PutTextFit(&img, RandomLine(rng, words), box, color, cv::FONT_HERSHEY_PLAIN, 1);
      }
    } else {
      TextBlock(
          &img,
          Rect(win.x + win.width / 20, win.y + bar + bar / 2, win.width * 9 / 10, wh - 2 * bar),
          Scalar::all(40), line, rng);
    }
  }
  cv::rectangle(img,
                Rect(screen.x, screen.y + screen.height - screen.height / 16, screen.width,
                     screen.height / 16),
                Scalar::all(45), cv::FILLED);
  for (int k = 0; k < 8; ++k) {
    cv::rectangle(
        img,
        Rect(screen.x + screen.width / 40 + k * screen.height / 13,
             screen.y + screen.height - screen.height / 20, screen.height / 20, screen.height / 28),
        RandomColor(rng), cv::FILLED);
  }
  Mat out;
  cv::resize(img, out, cv::Size(n, n), 0, 0, cv::INTER_LINEAR);
  return out;
}

Mat DrawCabinetFront(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const double width = spec.a, height = spec.b;
  const double scale = n / std::max(width, height);  // px per metre
  const int w = std::max(8, static_cast<int>(width * scale)),
            h = std::max(8, static_cast<int>(height * scale));
  const Scalar body = spec.color;
  Mat img(h, w, CV_8UC3, body);
  Modulate(&img, Fractal(w, h, 4, 4, 3, 0.5, rng), 0.05);
  const int gap = std::max(1, static_cast<int>(0.004 * scale));
  const int margin = std::max(2, static_cast<int>(0.02 * scale));
  const bool drawers = height < 1.2 ? rng->Bernoulli(0.5) : rng->Bernoulli(0.2);
  const int cols = width > 0.7 ? 2 : 1;
  const int rows = drawers ? rng->UniformInt(2, 4) : (height > 1.4 ? 2 : 1);
  const Scalar handle = rng->Bernoulli(0.5) ? Scalar::all(200) : Scalar::all(40);
  const Scalar line = Scale(body, 0.55);
  for (int i = 0; i < (drawers ? 1 : cols); ++i) {
    const int cw = (w - 2 * margin) / (drawers ? 1 : cols);
    for (int j = 0; j < rows; ++j) {
      const int ch = (h - 2 * margin) / rows;
      const Rect d(margin + i * cw + gap, margin + j * ch + gap, cw - 2 * gap, ch - 2 * gap);
      cv::rectangle(img, d, line, std::max(1, gap), cv::LINE_AA);
      const int inset = std::max(2, static_cast<int>(0.04 * scale));
      if (!drawers && rng->Bernoulli(0.6)) {
        cv::rectangle(img,
                      Rect(d.x + inset, d.y + inset, d.width - 2 * inset, d.height - 2 * inset),
                      Scale(body, 0.8), std::max(1, gap), cv::LINE_AA);
      }
      if (drawers) {
        const int hw = d.width / 4;
        cv::rectangle(img,
                      Rect(d.x + d.width / 2 - hw / 2, d.y + d.height / 4, hw,
                           std::max(2, static_cast<int>(0.015 * scale))),
                      handle, cv::FILLED, cv::LINE_AA);
        if (rng->Bernoulli(0.5)) {
          const Rect label(d.x + d.width / 2 - hw / 3, d.y + d.height / 2, hw * 2 / 3,
                           std::max(4, d.height / 6));
          cv::rectangle(img, label, Scalar::all(240), cv::FILLED);
          PutTextFit(&img, RandomWord(rng),
                     Rect(label.x + 1, label.y + 1, label.width - 2, label.height - 2),
                     Scalar::all(30), cv::FONT_HERSHEY_SIMPLEX, 1);
        }
      } else {
        const int hx =
            (cols == 2) ? (i == 0 ? d.x + d.width - inset : d.x + inset) : d.x + d.width - inset;
        const int hh = std::max(4, static_cast<int>(std::min(0.15, d.height / scale / 3) * scale));
        cv::rectangle(img,
                      Rect(hx - 2, d.y + d.height / 2 - hh / 2,
                           std::max(2, static_cast<int>(0.012 * scale)), hh),
                      handle, cv::FILLED, cv::LINE_AA);
        if (rng->Bernoulli(0.3)) {
          cv::circle(img, Point(hx, d.y + d.height / 2 - hh), std::max(1, hh / 10),
                     Scalar::all(120), cv::FILLED, cv::LINE_AA);
        }
      }
    }
  }
  if (rng->Bernoulli(0.5)) {  // a sticker or a sign
    const Rect s(w / 5, h / 8, w / 3, std::max(6, h / 14));
    cv::rectangle(img, s, RandomColor(rng), cv::FILLED);
    PutTextFit(&img, RandomWord(rng), Rect(s.x + 2, s.y + 1, s.width - 4, s.height - 2),
               Scalar::all(250), cv::FONT_HERSHEY_SIMPLEX, 1);
  }
  Mat out;
  cv::resize(img, out, cv::Size(n, n), 0, 0, cv::INTER_LINEAR);
  return out;
}

Mat DrawPlane(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const Scalar base = RandomHsv(rng, 0, 360, 0.05, 0.3, 0.6, 0.9);
  Mat img(n, n, CV_8UC3, base);
  Modulate(&img, Fractal(n, n, 4, 4, 6, 0.6, rng), 0.15);
  const int cells = std::max(1, n / 160);
  for (int j = 0; j < cells; ++j) {
    for (int i = 0; i < cells; ++i) {
      const int cw = n / cells;
      const int pw = static_cast<int>(cw * rng->Uniform(0.5, 0.85));
      const int ph = static_cast<int>(cw * rng->Uniform(0.5, 0.85));
      const Rect r(RandomPoint(rng, i * cw, i * cw + cw - pw, j * cw, j * cw + cw - ph),
                   cv::Size(pw, ph));
      if (rng->Bernoulli(0.25)) {
        DrawWhiteboard(&img, r, rng);
      } else {
        DrawPoster(&img, r, rng);
      }
    }
  }
  Modulate(&img, Fractal(n, n, n / 8, n / 8, 2, 0.5, rng), 0.04);
  return img;
}

// ---- The figure ---------------------------------------------------------------------------

void ClothPattern(Mat* img, int pattern, const Scalar& c1, const Scalar& c2, Rng* rng) {
  const int n = img->cols;
  img->setTo(c1);
  const int period = std::max(4, n / rng->UniformInt(6, 16));
  switch (pattern) {
    case 1:  // horizontal stripes (across the bone axis)
      for (int y = 0; y < n; y += period) {
        cv::rectangle(*img, Rect(0, y, n, period / 2), c2, cv::FILLED);
      }
      break;
    case 2: {  // vertical stripes; the period divides the width so the texture wraps
      const int count = std::max(2, n / period);
      for (int k = 0; k < count; ++k) {
        cv::rectangle(*img, Rect(k * n / count, 0, std::max(1, n / count / 3), n), c2, cv::FILLED);
      }
      break;
    }
    case 3: {  // checks
      const int count = std::max(2, n / period);
      Mat over = img->clone();
      for (int k = 0; k < count; ++k) {
        cv::rectangle(over, Rect(k * n / count, 0, n / count / 2, n), c2, cv::FILLED);
        cv::rectangle(over, Rect(0, k * n / count, n, n / count / 2), c2, cv::FILLED);
        cv::rectangle(over,
                      Rect(k * n / count + n / count * 3 / 4, 0, std::max(1, n / count / 12), n),
                      Scale(c2, 0.4), cv::FILLED);
      }
      cv::addWeighted(*img, 0.45, over, 0.55, 0.0, *img);
      break;
    }
    case 4: {  // dots
      const int count = std::max(2, n / period);
      for (int j = 0; j < count; ++j) {
        for (int k = 0; k < count; ++k) {
          cv::circle(*img, Point(k * n / count + (j % 2) * n / count / 2, j * n / count),
                     std::max(1, n / count / 5), c2, cv::FILLED, cv::LINE_AA);
        }
      }
      break;
    }
    default:
      break;
  }
}

Mat DrawShirt(const TextureSpec& spec, bool chest, Rng* rng) {
  const int n = spec.size;
  const FigureStyle& st = spec.style;
  Mat img(n, n, CV_8UC3);
  Rng pattern_rng = rng->Fork(1);  // the same pattern on the sleeves and the chest
  ClothPattern(&img, st.shirt_pattern, st.shirt, st.shirt2, &pattern_rng);
  Rng noise_rng = rng->Fork(2);
  Modulate(&img, Fractal(n, n, n / 4, n / 4, 2, 0.5, &noise_rng), 0.08);  // weave
  Modulate(&img, Fractal(n, n, 3, 6, 3, 0.5, &noise_rng), 0.10);          // folds
  if (chest) {
    // A print on the front (u = 0.5), on the upper half of the chest (v from the top).
    Rng print_rng = rng->Fork(3);
    const int cx = n / 2, cy = static_cast<int>(n * 0.32);
    const int r = n / 14;
    switch (print_rng.UniformInt(0, 3)) {
      case 0:
        cv::circle(img, Point(cx, cy), r, st.print, cv::FILLED, cv::LINE_AA);
        cv::circle(img, Point(cx, cy), r / 2, st.shirt, cv::FILLED, cv::LINE_AA);
        break;
      case 1:
        PutTextFit(&img, RandomWord(&print_rng), Rect(cx - 2 * r, cy - r / 2, 4 * r, r), st.print,
                   cv::FONT_HERSHEY_DUPLEX, 2);
        break;
      case 2:
        cv::rectangle(img, Rect(cx - r, cy - r, 2 * r, 2 * r), st.print, cv::FILLED);
        DrawShapes(&img, Rect(cx - r, cy - r, 2 * r, 2 * r), 5, &print_rng);
        break;
      default:  // a chest pocket on the figure's left (u > 0.5)
        cv::rectangle(img, Rect(cx + r / 2, cy - r / 2, r, r * 6 / 5), Scale(st.shirt, 0.75), 2,
                      cv::LINE_AA);
        break;
    }
    // Buttons or a zip down the front.
    if (print_rng.Bernoulli(0.5)) {
      for (int y = n / 10; y < n * 9 / 10; y += n / 9) {
        cv::circle(img, Point(cx, y), std::max(1, n / 110), Scale(st.shirt, 0.5), cv::FILLED,
                   cv::LINE_AA);
      }
    }
  }
  return img;
}

Mat DrawTrousers(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const FigureStyle& st = spec.style;
  Mat img(n, n, CV_8UC3, st.trousers);
  if (st.trousers_pattern == 1) {  // denim: diagonal twill and fading
    for (int y = 0; y < n; ++y) {
      cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
      for (int x = 0; x < n; ++x) {
        if (((x + y) / 2) % 3 == 0) {
          for (int ch = 0; ch < 3; ++ch) row[x][ch] = cv::saturate_cast<uint8_t>(row[x][ch] * 1.25);
        }
      }
    }
    Modulate(&img, Fractal(n, n, 2, 8, 4, 0.5, rng), 0.18);
  } else if (st.trousers_pattern == 2) {
    ClothPattern(&img, 3, st.trousers, st.trousers2, rng);
  }
  Modulate(&img, Fractal(n, n, n / 4, n / 4, 2, 0.5, rng), 0.07);
  Modulate(&img, Fractal(n, n, 3, 8, 3, 0.5, rng), 0.12);  // creases
  // Side seams at u = 0 and 0.5 +- 0.25.
  for (int x : {n / 4, 3 * n / 4}) {
    cv::line(img, Point(x, 0), Point(x, n), Scale(st.trousers, 0.65), std::max(1, n / 200));
  }
  return img;
}

Mat DrawSkin(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  Mat img(n, n, CV_8UC3, spec.style.skin);
  Modulate(&img, Fractal(n, n, 4, 4, 4, 0.5, rng), 0.06);
  return img;
}

// Equirectangular: u = longitude (front at 0.5, the figure's left at u > 0.5), v =
// colatitude from the top of the head.
Mat DrawHead(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  const FigureStyle& st = spec.style;
  Mat img(n, n, CV_8UC3, st.skin);
  Modulate(&img, Fractal(n, n, 4, 4, 4, 0.5, rng), 0.05);
  auto P = [n](double u, double v) {
    return Point(static_cast<int>(u * n), static_cast<int>(v * n));
  };
  auto S = [n](double du, double dv) {
    return cv::Size(std::max(1, static_cast<int>(du * n)), std::max(1, static_cast<int>(dv * n)));
  };
  const Scalar dark = Scale(st.skin, 0.7);
  // Ears at the sides.
  cv::ellipse(img, P(0.25, 0.52), S(0.025, 0.07), 0, 0, 360, Scale(st.skin, 0.85), cv::FILLED,
              cv::LINE_AA);
  cv::ellipse(img, P(0.75, 0.52), S(0.025, 0.07), 0, 0, 360, Scale(st.skin, 0.85), cv::FILLED,
              cv::LINE_AA);
  // Eyes, brows, nose, mouth.
  for (double side : {-1.0, 1.0}) {
    const double u = 0.5 + side * 0.062;
    cv::ellipse(img, P(u, 0.46), S(0.03, 0.018), 0, 0, 360, Scalar::all(235), cv::FILLED,
                cv::LINE_AA);
    cv::circle(img, P(u, 0.46), std::max(1, n / 70), Hsv(rng->Uniform(15, 220), 0.6, 0.35),
               cv::FILLED, cv::LINE_AA);
    cv::circle(img, P(u, 0.46), std::max(1, n / 160), Scalar::all(10), cv::FILLED, cv::LINE_AA);
    cv::ellipse(img, P(u, 0.43), S(0.035, 0.012), 0, 180, 360, Scale(st.hair, 0.9),
                std::max(1, n / 120), cv::LINE_AA);
  }
  cv::line(img, P(0.5, 0.47), P(0.505, 0.56), dark, std::max(1, n / 200), cv::LINE_AA);
  cv::ellipse(img, P(0.5, 0.565), S(0.018, 0.008), 0, 0, 180, dark, std::max(1, n / 200),
              cv::LINE_AA);
  cv::ellipse(img, P(0.5, 0.63), S(0.04, 0.014), 0, 0, 360, Mix(st.skin, Scalar(70, 60, 170), 0.5),
              cv::FILLED, cv::LINE_AA);
  cv::line(img, P(0.465, 0.63), P(0.535, 0.63), Scale(st.skin, 0.45), std::max(1, n / 220),
           cv::LINE_AA);
  // Hair: the top everywhere, and the back down to the neck (or the shoulders).
  Mat hair(n, n, CV_8UC3, st.hair);
  Modulate(&hair, Fractal(n, n, n / 8, 4, 3, 0.5, rng), 0.25);  // strands along v
  const double back_v = st.hair_style == 1 ? 0.92 : (st.hair_style == 2 ? 0.3 : 0.66);
  const double top_v = st.hair_style == 2 ? 0.12 : 0.34;
  for (int y = 0; y < n; ++y) {
    const double v = (y + 0.5) / n;
    cv::Vec3b* row = img.ptr<cv::Vec3b>(y);
    const cv::Vec3b* h = hair.ptr<cv::Vec3b>(y);
    for (int x = 0; x < n; ++x) {
      const double u = (x + 0.5) / n;
      // Distance from the front (0 at the face centre, 1 at the back).
      const double back = std::abs(u - 0.5) * 2.0;
      // The hairline: top_v at the front, rising smoothly to back_v behind the ears.
      const double w = std::clamp((back - 0.35) / 0.35, 0.0, 1.0);
      const double limit = top_v + (back_v - top_v) * w * w * (3 - 2 * w);
      if (v < limit) row[x] = h[x];
    }
  }
  return img;
}

Mat DrawShoes(const TextureSpec& spec, Rng* rng) {
  const int n = spec.size;
  Mat img(n, n, CV_8UC3, spec.style.shoes);
  Modulate(&img, Fractal(n, n, 8, 8, 3, 0.5, rng), 0.1);
  // The sole: the bottom of the foot capsule is at u = 0.5 (its part z points down).
  const Scalar sole = rng->Bernoulli(0.5) ? Scalar::all(230) : Scalar::all(35);
  cv::rectangle(img, Rect(n * 3 / 8, 0, n / 4, n), sole, cv::FILLED);
  return img;
}

}  // namespace

const float* SrgbToLinearTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear(i / 255.0);
    return t;
  }();
  return table.data();
}

int NearestPowerOfTwo(int n) {
  int p = 8;
  while (p < n && static_cast<double>(p) * 2.0 <= n * std::sqrt(2.0)) p *= 2;
  // p is now the largest power of two <= n * sqrt(2), i.e. the nearest in log scale.
  return p;
}

Texture Texture::FromBgr(const cv::Mat& bgr) {
  THROW_CHECK(bgr.type() == CV_8UC3 && !bgr.empty());
  THROW_CHECK_MSG((bgr.cols & (bgr.cols - 1)) == 0 && (bgr.rows & (bgr.rows - 1)) == 0,
                  "texture sides must be powers of two, got " << bgr.cols << "x" << bgr.rows);
  Texture texture;
  texture.width = bgr.cols;
  texture.height = bgr.rows;
  // The levels as plain BGRA images; the pyramid is averaged in linear light.
  std::vector<cv::Mat> images;
  {
    cv::Mat level0;
    cv::cvtColor(bgr, level0, cv::COLOR_BGR2BGRA);
    images.push_back(level0);
  }
  const float* to_linear = SrgbToLinearTable();
  const uint8_t* to_srgb = LinearToSrgbTable();
  cv::Mat linear(bgr.rows, bgr.cols, CV_32FC3);
  for (int y = 0; y < bgr.rows; ++y) {
    const cv::Vec3b* in = bgr.ptr<cv::Vec3b>(y);
    cv::Vec3f* out = linear.ptr<cv::Vec3f>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      out[x] = cv::Vec3f(to_linear[in[x][0]], to_linear[in[x][1]], to_linear[in[x][2]]);
    }
  }
  while (linear.cols > 1 || linear.rows > 1) {
    cv::Mat smaller;
    cv::resize(linear, smaller,
               cv::Size(std::max(1, linear.cols / 2), std::max(1, linear.rows / 2)), 0, 0,
               cv::INTER_AREA);
    cv::Mat level(smaller.rows, smaller.cols, CV_8UC4);
    for (int y = 0; y < smaller.rows; ++y) {
      const cv::Vec3f* in = smaller.ptr<cv::Vec3f>(y);
      cv::Vec4b* out = level.ptr<cv::Vec4b>(y);
      for (int x = 0; x < smaller.cols; ++x) {
        for (int ch = 0; ch < 3; ++ch) {
          const int i = static_cast<int>(std::clamp(in[x][ch], 0.0f, 1.0f) * 4095.0f + 0.5f);
          out[x][ch] = to_srgb[i];
        }
        out[x][3] = 255;
      }
    }
    images.push_back(level);
    linear = smaller;
  }
  // All levels in one buffer, rows padded (see the header).
  size_t total = 0;
  std::vector<size_t> offsets;
  for (const cv::Mat& image : images) {
    Level view;
    view.step = static_cast<size_t>(image.cols + kPad) * 4;
    view.width128 = 128.0f * static_cast<float>(image.cols);
    view.height128 = 128.0f * static_cast<float>(image.rows);
    view.mask_x = image.cols - 1;
    view.mask_y = image.rows - 1;
    texture.views.push_back(view);
    offsets.push_back(total);
    total += view.step * image.rows;
    total = (total + 63) & ~size_t{63};
  }
  // Huge pages where the system grants them (a hint; it works without).
  constexpr size_t kHuge = size_t{2} << 20;
  const size_t bytes = (total + kHuge - 1) / kHuge * kHuge;
  void* memory = std::aligned_alloc(kHuge, bytes);
  THROW_CHECK_MSG(memory != nullptr, "out of memory for a texture of " << bytes << " bytes");
#if defined(__linux__) && defined(MADV_HUGEPAGE)
  madvise(memory, bytes, MADV_HUGEPAGE);
#endif
  texture.storage.reset(static_cast<uint8_t*>(memory), [](uint8_t* p) { std::free(p); });
  for (size_t l = 0; l < images.size(); ++l) {
    Level& view = texture.views[l];
    uint8_t* base = texture.storage.get() + offsets[l];
    view.data = base;
    const cv::Mat& image = images[l];
    for (int y = 0; y < image.rows; ++y) {
      uint8_t* dst = base + view.step * y;
      std::memcpy(dst, image.ptr(y), static_cast<size_t>(image.cols) * 4);
      for (int x = 0; x < kPad; ++x) {
        std::memcpy(dst + static_cast<size_t>(image.cols + x) * 4,
                    image.ptr(y) + static_cast<size_t>(x % image.cols) * 4, 4);
      }
    }
  }
  return texture;
}

cv::Mat Texture::LevelImage(int level) const {
  THROW_CHECK(level >= 0 && level < static_cast<int>(views.size()));
  const Level& view = views[level];
  const int w = view.mask_x + 1, h = view.mask_y + 1;
  cv::Mat bgr(h, w, CV_8UC3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const uint8_t* p = view.data + view.step * y + static_cast<size_t>(x) * 4;
      bgr.at<cv::Vec3b>(y, x) = cv::Vec3b(p[0], p[1], p[2]);
    }
  }
  return bgr;
}

FigureStyle RandomFigureStyle(Rng* rng) {
  FigureStyle st;
  // Skin tones from light to dark (BGR).
  static const Scalar kSkin[] = {Scalar(180, 205, 240), Scalar(150, 180, 225),
                                 Scalar(120, 160, 210), Scalar(95, 130, 190),
                                 Scalar(70, 100, 150),  Scalar(50, 70, 110)};
  st.skin = Jitter(kSkin[rng->UniformInt(0, 5)], 0.05, rng);
  static const Scalar kHair[] = {Scalar(20, 25, 30),   Scalar(30, 45, 70),    Scalar(40, 70, 110),
                                 Scalar(70, 130, 190), Scalar(150, 150, 155), Scalar(25, 40, 120)};
  st.hair = kHair[rng->UniformInt(0, 5)];
  st.hair_style = rng->UniformInt(0, 9) < 6 ? 0 : (rng->Bernoulli(0.7) ? 1 : 2);
  st.shirt = RandomHsv(rng, 0, 360, 0.2, 0.9, 0.3, 0.95);
  st.shirt2 = rng->Bernoulli(0.5) ? Scalar::all(rng->Bernoulli(0.5) ? 240 : 30)
                                  : RandomHsv(rng, 0, 360, 0.3, 0.9, 0.3, 0.95);
  st.shirt_pattern = rng->UniformInt(0, 4);
  st.print = RandomColor(rng);
  const int trousers = rng->UniformInt(0, 3);
  st.trousers = trousers == 0   ? Scalar(120, 70, 35)                // denim blue
                : trousers == 1 ? Scalar(110, 150, 175)              // khaki
                : trousers == 2 ? Scalar::all(rng->Uniform(25, 60))  // black / dark grey
                                : RandomHueValue(rng, 0, 360, 0.3, 0.25, 0.55);
  st.trousers = Jitter(st.trousers, 0.08, rng);
  st.trousers2 = Scale(st.trousers, 0.6);
  st.trousers_pattern = trousers == 0 ? 1 : (rng->Bernoulli(0.15) ? 2 : 0);
  const double shoe = rng->Uniform();
  st.shoes = shoe < 0.55   ? Scalar::all(rng->Uniform(15, 50))            // black
             : shoe < 0.75 ? RandomHueValue(rng, 15, 35, 0.6, 0.2, 0.45)  // brown
             : shoe < 0.9  ? Scalar::all(rng->Uniform(215, 245))          // white
                           : RandomHueValue(rng, 0, 360, 0.6, 0.4, 0.8);
  st.short_sleeves = rng->Bernoulli(0.35);
  return st;
}

Texture BuildTexture(const TextureSpec& spec) {
  THROW_CHECK_GE(spec.size, 8);
  Rng rng(spec.seed);
  cv::Mat img;
  switch (spec.kind) {
    case TextureKind::kWalls:
      img = DrawWalls(spec, &rng);
      break;
    case TextureKind::kFloor:
      img = DrawFloor(spec, &rng);
      break;
    case TextureKind::kCeiling:
      img = DrawCeiling(spec, &rng);
      break;
    case TextureKind::kWood:
      img = DrawWood(spec, &rng);
      break;
    case TextureKind::kMetal:
      img = DrawMetal(spec, &rng);
      break;
    case TextureKind::kBooks:
      img = DrawBooks(spec, &rng);
      break;
    case TextureKind::kScreen:
      img = DrawScreen(spec, &rng);
      break;
    case TextureKind::kCabinetFront:
      img = DrawCabinetFront(spec, &rng);
      break;
    case TextureKind::kPlane:
      img = DrawPlane(spec, &rng);
      break;
    case TextureKind::kShirt:
      img = DrawShirt(spec, false, &rng);
      break;
    case TextureKind::kChest:
      img = DrawShirt(spec, true, &rng);
      break;
    case TextureKind::kTrousers:
      img = DrawTrousers(spec, &rng);
      break;
    case TextureKind::kSkin:
      img = DrawSkin(spec, &rng);
      break;
    case TextureKind::kHead:
      img = DrawHead(spec, &rng);
      break;
    case TextureKind::kShoes:
      img = DrawShoes(spec, &rng);
      break;
  }
  return Texture::FromBgr(img);
}

}  // namespace scene_internal
}  // namespace pairdepth
