// granprobe as a library (docs/api.md): the incremental response of 2D granular packings.
//   #include <granprobe/granprobe.h>
//   auto s = granprobe::api::State::Load("q1.40.h5");
//   auto c = granprobe::api::ComputeModuli(s);
//   auto p = granprobe::api::RunProbes(s, granprobe::api::ProbeSet("inplane", s));
// Bad input throws granprobe::InputError; solver outcomes are statuses of the summaries.
#pragma once

#include <granprobe/analysis.h>
#include <granprobe/campaign.h>
#include <granprobe/error.h>
#include <granprobe/moduli.h>
#include <granprobe/probe.h>
#include <granprobe/protocols.h>
#include <granprobe/state.h>
#include <granprobe/version.h>
