#pragma once
// Order statistics of a sample, the one home for them (they were written six times).

#include <vector>

namespace pairdepth {

// The nearest-rank quantile: the element of rank round(q (n − 1)) in sorted order, q in
// [0, 1] (an element of the sample, never an interpolation). 0 for an empty sample.
// Quantile(v, 0.5) is the upper median: the (n/2)-th element.
double Quantile(std::vector<double> values, double q);
// The same on a vector it may reorder (no copy).
double QuantileInPlace(std::vector<double>* values, double q);
float QuantileInPlace(std::vector<float>* values, double q);

// The median: the middle element, or the mean of the two middle ones for an even count.
// 0 for an empty sample.
double Median(std::vector<double> values);

}  // namespace pairdepth
