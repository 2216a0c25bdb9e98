#include "pairdepth/util/stats.h"

#include <algorithm>
#include <cmath>

namespace pairdepth {
namespace {

template <typename T>
T NearestRank(std::vector<T>* values, double q) {
  if (values->empty()) return T(0);
  const double rank = std::clamp(q, 0.0, 1.0) * static_cast<double>(values->size() - 1);
  const size_t k = std::min(values->size() - 1, static_cast<size_t>(rank + 0.5));
  std::nth_element(values->begin(), values->begin() + static_cast<std::ptrdiff_t>(k),
                   values->end());
  return (*values)[k];
}

}  // namespace

double Quantile(std::vector<double> values, double q) { return NearestRank(&values, q); }
double QuantileInPlace(std::vector<double>* values, double q) { return NearestRank(values, q); }
float QuantileInPlace(std::vector<float>* values, double q) { return NearestRank(values, q); }

double Median(std::vector<double> values) {
  if (values.empty()) return 0.0;
  const size_t mid = values.size() / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid), values.end());
  if (values.size() % 2 == 1) return values[mid];
  const double upper = values[mid];
  const double lower =
      *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(mid));
  return 0.5 * (lower + upper);
}

}  // namespace pairdepth
