#pragma once
// A sensor's capture clock from its recorded timestamps.
//
// A depth camera captures on its own crystal: frame k at start + k · period (drift over a
// take is a slightly different period). What a recording holds is that instant plus
// noise from where it was stamped (USB arrival, a driver thread, the phone's run loop):
// 1–3 ms per frame, independent from frame to frame. Taken as they are, those stamps put
// their noise straight into Δ: a 3 s take fixes Δ on a few dozen moving frames, and their
// stamps average to an error of about a millisecond. Fitted to the grid they were captured
// on, the ~90 stamps of the same take give each frame's capture instant to σ/√N: a few
// tenths of a millisecond. This is the fit, with the checks that say whether a recording's
// clock is regular enough to trust it (a variable frame rate, an auto-exposure slowing
// the sensor down or a hiccup of the stamping thread that shifts the rest are not).

#include <string>
#include <vector>

namespace pairdepth {

struct ClockFit {
  bool regular = false;          // the stamps lie on one grid of frame slots (else: why not)
  std::string reason;            // why not, when !regular
  double period_s = 0.0;         // fitted frame period
  double start_s = 0.0;          // the fitted instant of slot 0 (the first frame's)
  std::vector<long long> slots;  // each frame's slot (dropped frames leave gaps)
  std::vector<double> fitted_s;  // start + slot · period: each frame's capture instant
  double noise_s = 0.0;          // robust σ of the stamps about the grid
  int outliers = 0;              // stamps beyond 5σ of the grid (not used in the fit)
  // 1-σ of the fitted instant at the mean of slots in [first, last] (the uncertainty a
  // constant shared by those frames carries, e.g. Δ fixed on them).
  double MeanInstantStd(long long first, long long last) const;
  // Internal: the fit's covariance of (start, period) per unit noise variance.
  double c00 = 0.0, c01 = 0.0, c11 = 0.0;
};

// Fits `times_s` (strictly increasing) to start + slot · period. Not regular when there
// are fewer than 8 stamps, more than 2 % of the gaps are not close to a whole number of
// periods (a few are one stamp's noise; their slots are read from the line), the stamps
// scatter more than an eighth of a period, or a stretch of them drifts off the line by
// more than their noise allows (a change of rate or a jump).
ClockFit FitRegularClock(const std::vector<double>& times_s);

}  // namespace pairdepth
