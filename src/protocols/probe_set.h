// Probe directions and amplitudes of DESIGN.md §4. A direction is a unit 3-vector
// δσ⃗/|δσ⃗| = (δσ11, δσ22, √2·δσ12)/|·|; the probe at amplitude k applies
// δσ⃗ = k·base·direction (base = 2√2·10⁻³ P by default).
#pragma once
#include <string>
#include <vector>

#include "src/model/observables.h"

namespace granprobe {

struct ProbeDirection {
  std::string label;  // e.g. "a030", "a045+", "shear-", "neutral+"
  Vec3 unit;          // |unit| = 1
  // Angle of the in-plane part (δσ1, δσ2) from axis 1, degrees in [0, 360); NaN if none.
  double AlphaDegrees() const;
};

// Named sets: inplane (12), outofplane (16), shear (2), neutral (±σ⃗₀/|σ⃗₀|), custom (file).
// `stress0` is the state's σ⃗₀ (needed by neutral). Throws InputError on an unknown set name.
std::vector<ProbeDirection> MakeProbeSet(const std::string& set, const Vec3& stress0,
                                         const std::string& directions_file = "");

// Reads a custom directions file: CSV with a header line "dsig1,dsig2,dsig3" (optional
// `label` column), one direction per line, normalised on reading. Zero, non-finite or
// malformed rows are InputErrors naming the file and line.
std::vector<ProbeDirection> ReadDirectionsFile(const std::string& path);

// "1:12" (inclusive range, step 1), "a:b:s", or "1,2,4,8": positive finite multipliers in
// increasing order. Throws InputError naming the text.
std::vector<double> ParseAmplitudes(const std::string& text);

}  // namespace granprobe
