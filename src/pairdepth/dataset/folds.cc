#include "pairdepth/dataset/folds.h"

#include <cmath>
#include <numeric>
#include <random>

#include "pairdepth/util/check.h"

namespace pairdepth {

std::string FoldName(Fold fold) {
  switch (fold) {
    case Fold::kP1:
      return "P1";
    case Fold::kP2:
      return "P2";
    case Fold::kTest:
      return "Ptest";
  }
  return "?";
}

Fold ParseFoldName(const std::string& name) {
  if (name == "P1") return Fold::kP1;
  if (name == "P2") return Fold::kP2;
  if (name == "Ptest") return Fold::kTest;
  THROW_INPUT_ERROR << "fold '" << name << "': expected P1, P2 or Ptest";
  return Fold::kP1;
}

void FoldOptions::Check() const {
  if (!(test_share >= 0.0 && test_share < 1.0)) {
    THROW_INPUT_ERROR << "test share " << test_share << ": need 0 <= share < 1";
  }
}

std::vector<Fold> AssignFolds(const std::vector<size_t>& frames, const FoldOptions& options) {
  options.Check();
  const size_t n = frames.size();
  std::vector<Fold> folds(n, Fold::kP1);
  if (n <= 1) return folds;
  if (n == 2) {
    folds[1] = Fold::kP2;
    return folds;
  }
  // Fisher–Yates with j = draw mod (i + 1): the modulo bias (< 2^-50 for a handful of
  // sequences) is irrelevant here, and the arithmetic is fully specified.
  std::mt19937_64 rng(options.seed);
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  for (size_t i = n - 1; i > 0; --i) {
    const size_t j = static_cast<size_t>(rng() % (i + 1));
    std::swap(order[i], order[j]);
  }
  size_t tests = static_cast<size_t>(std::lround(options.test_share * static_cast<double>(n)));
  tests = std::max<size_t>(1, std::min(tests, n - 2));  // P1 and P2 need one sequence each
  size_t frames_p1 = 0, frames_p2 = 0;
  for (size_t k = 0; k < n; ++k) {
    const size_t s = order[k];
    if (k < tests) {
      folds[s] = Fold::kTest;
    } else if (frames_p1 <= frames_p2) {
      folds[s] = Fold::kP1;
      frames_p1 += std::max<size_t>(frames[s], 1);
    } else {
      folds[s] = Fold::kP2;
      frames_p2 += std::max<size_t>(frames[s], 1);
    }
  }
  return folds;
}

}  // namespace pairdepth
