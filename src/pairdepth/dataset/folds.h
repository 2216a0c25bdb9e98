#pragma once
// Folds for out-of-fold training (paper section 5): sequences are split into P1, P2 and
// Ptest; U1 trains on P1 and predicts P2, U2 the reverse, U on P1 + P2 predicts Ptest.
// A sequence is never split: frames of one take are strongly correlated, so a model must
// not be scored on frames whose neighbours it trained on.

#include <cstdint>
#include <string>
#include <vector>

namespace pairdepth {

enum class Fold { kP1, kP2, kTest };
std::string FoldName(Fold fold);              // "P1", "P2", "Ptest"
Fold ParseFoldName(const std::string& name);  // InputError for anything else

struct FoldOptions {
  double test_share = 0.2;  // share of sequences in Ptest (at least one when >= 3 sequences)
  uint64_t seed = 0;        // the same seed and sequences give the same folds
  void Check() const;
};

// One fold per sequence, in the order given. `frames[k]` (the number of LQ frames of
// sequence k) balances P1 and P2. With 3 or more sequences: max(1, round(test_share·n))
// go to Ptest, chosen at random by `seed`; the rest are dealt in a seeded random order to
// whichever of P1/P2 has fewer frames so far. With 2 sequences: P1 and P2 (no Ptest);
// with 1: P1. The draw uses mt19937_64 with our own index arithmetic (not
// std::shuffle/uniform_int_distribution, whose results differ between standard
// libraries), so folds are the same on every platform.
std::vector<Fold> AssignFolds(const std::vector<size_t>& frames, const FoldOptions& options);

}  // namespace pairdepth
