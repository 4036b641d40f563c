// Load a state, compute its elastic moduli, follow one in-plane probe direction, print the
// strain response and its plastic part (docs/api.md). Exit 0 on success, 1 if a solver did not
// converge, 2 on bad input.
//   probe_one STATE.h5 [DIRECTION_INDEX]
#include <cstdio>
#include <cstdlib>
#include <string>

#include <granprobe/granprobe.h>

int main(int argc, char** argv) {
  namespace gp = granprobe::api;
  if (argc < 2) {
    std::fprintf(stderr, "usage: probe_one STATE.h5 [DIRECTION_INDEX]\n");
    return 2;
  }
  try {
    const gp::State state = gp::State::Load(argv[1]);
    std::printf("granprobe %s: %s\n", gp::Version(), state.Info().BriefReport().c_str());

    const gp::ModuliSummary moduli = gp::ComputeModuli(state);
    std::printf("moduli: %s\n", moduli.BriefReport().c_str());
    if (!moduli.ok()) return 1;

    const std::vector<gp::ProbeDirection> inplane = gp::ProbeSet("inplane", state);
    const int index = argc > 2 ? std::atoi(argv[2]) : 1;
    if (index < 0 || index >= static_cast<int>(inplane.size())) throw granprobe::InputError("DIRECTION_INDEX: 0 to 11");
    gp::ProbeOptions options;     // quasistatic, base 2√2·10⁻³ P
    options.amplitudes = {1, 2, 3};
    options.polish = true;        // accept a state equilibrated to a looser tolerance
    const gp::ProbeSummary probe = gp::RunProbes(state, {inplane[index]}, options);
    for (const std::string& w : probe.warnings) std::printf("warning: %s\n", w.c_str());
    std::printf("direction %s (alpha = %g deg):\n", inplane[index].label.c_str(), probe.records.front().alpha);
    std::printf("%4s %12s %12s %12s %12s %12s\n", "k", "deps1", "deps2", "deps_p1", "deps_p2", "status");
    for (const gp::ProbeRecord& r : probe.records)
      std::printf("%4g %12.4e %12.4e %12.4e %12.4e %12s\n", r.k, r.deps[0], r.deps[1], r.deps_p[0], r.deps_p[1],
                  r.status.c_str());
    std::printf("probe: %s\n", probe.BriefReport().c_str());
    return probe.ok() ? 0 : 1;
  } catch (const granprobe::InputError& e) {
    std::fprintf(stderr, "probe_one: error: %s\n", e.what());
    return 2;
  }
}
