// Public moduli (include/granprobe/moduli.h) over src/analysis/moduli.h.
#include <granprobe/moduli.h>

#include <cstdio>

#include "src/analysis/moduli.h"
#include "src/api/convert.h"

namespace granprobe::api {

namespace {

granprobe::ModuliOptions FromApi(const ModuliOptions& o) {
  granprobe::ModuliOptions m;
  m.geometric = o.geometric;
  m.regularization = o.regularization;
  m.coupling_tolerance = o.coupling_tolerance;
  return m;
}

}  // namespace

void ModuliOptions::Validate() const { FromApi(*this).Validate(); }

std::string ModuliSummary::BriefReport() const {
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s: C11 %.6g C12 %.6g C22 %.6g C33 %.6g (K_N), %d disks, z %.4g, %.3g s",
                status.c_str(), c11, c12, c22, c33, n_disks, z, seconds);
  return message.empty() ? std::string(buf) : std::string(buf) + "; " + message;
}

ModuliSummary ComputeModuli(const State& state, const ModuliOptions& options) {
  RequireDisks(state, "ComputeModuli");
  const granprobe::ModuliOptions o = FromApi(options);
  o.Validate();
  const granprobe::ModuliSummary s = granprobe::ComputeModuli(state.internal(), o);
  ModuliSummary out;
  switch (s.status) {
    case granprobe::ModuliSummary::Status::kOk: out.status = "ok"; break;
    case granprobe::ModuliSummary::Status::kSingular: out.status = "singular"; break;
    case granprobe::ModuliSummary::Status::kIndefinite: out.status = "indefinite"; break;
    default: out.status = "failure"; break;
  }
  out.message = s.message;
  out.C = ToApi(s.C);
  out.C_affine = ToApi(s.C_affine);
  out.c11 = s.c11;
  out.c12 = s.c12;
  out.c22 = s.c22;
  out.c33 = s.c33;
  out.c11_affine = s.c11_affine;
  out.c12_affine = s.c12_affine;
  out.c22_affine = s.c22_affine;
  out.c33_affine = s.c33_affine;
  out.asymmetry = s.asymmetry;
  out.n_disks = s.n_disks;
  out.n_rattlers = s.n_rattlers;
  out.n_contacts = s.n_contacts;
  out.n_mechanisms = s.n_mechanisms;
  out.z = s.z;
  out.z_backbone = s.z_backbone;
  out.unstable_disks = s.unstable_disks;
  out.warnings = s.warnings;
  out.seconds = s.total_seconds;
  return out;
}

}  // namespace granprobe::api
