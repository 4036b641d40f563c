// Conversions between the public API's plain types (include/granprobe) and the internal ones.
#pragma once
#include <string>

#include <granprobe/probe.h>
#include <granprobe/state.h>
#include "src/io/probe_table.h"
#include "src/model/observables.h"
#include "src/model/parameters.h"
#include "src/protocols/probe.h"

namespace granprobe::api {

inline Vec3 ToApi(const granprobe::Vec3& v) { return {v[0], v[1], v[2]}; }
inline granprobe::Vec3 FromApi(const Vec3& v) { return granprobe::Vec3(v[0], v[1], v[2]); }
inline Mat3 ToApi(const granprobe::Mat3& m) {
  Mat3 out{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out[3 * r + c] = m(r, c);
  return out;
}
inline Mat2 ToApi(const granprobe::Mat2& m) { return {m(0, 0), m(0, 1), m(1, 0), m(1, 1)}; }
inline granprobe::Mat2 FromApi(const Mat2& m) {
  granprobe::Mat2 h;
  h << m[0], m[1], m[2], m[3];
  return h;
}
granprobe::Parameters FromApi(const Parameters& p);
Parameters ToApi(const granprobe::Parameters& p);
ProbeRecord ToApi(const granprobe::ProbeRecord& r);
granprobe::ProbeRecord FromApi(const ProbeRecord& r);
// InputError unless the state has disks (an empty State() is a valid value, not a packing).
void RequireDisks(const State& state, const char* function);
// Parses the solver names; InputError naming the text.
granprobe::ProbeOptions ToInternal(const ProbeOptions& o);

}  // namespace granprobe::api
