"""The Python module granprobe (issue 16, docs/api.md), under ctest (python_module; the state
comes from the fixture python_state, GRANPROBE_TEST_STATE). Runs with pytest or unittest.
- states: arrays in and out, constructors from arrays, save/load;
- moduli and a probe path agree with the CLI's on the same state, to the last digit;
- bad arguments (shapes, dtypes, NaN, negative radii, unknown names) raise ValueError naming
  the argument, and none of them crashes the interpreter (checked in a subprocess too);
- progress callbacks are called, and an exception they raise ends the solve and propagates;
- solves release the GIL (a Python thread keeps running during a probe).
"""
import json
import os
import subprocess
import sys
import tempfile
import threading
import time
import unittest

import numpy as np

import granprobe as gp

STATE = os.environ.get("GRANPROBE_TEST_STATE", "")
CLI = os.environ.get("GRANPROBE_CLI", "")


def two_disks():
    return dict(positions=np.array([[0.5, 0.5], [1.49, 0.5]]), radii=np.array([0.5, 0.5]),
                cell=np.array([[4.0, 0.0], [0.0, 4.0]]))


class StateTest(unittest.TestCase):
    def test_from_arrays_and_back(self):
        s = gp.State.from_arrays(**two_disks(), kn=1e4, mu=0.5)
        self.assertEqual(s.n, 2)
        np.testing.assert_allclose(s.positions, two_disks()["positions"])
        self.assertEqual(s.positions.shape, (2, 2))
        self.assertEqual(s.positions.dtype, np.float64)
        np.testing.assert_array_equal(s.cell, two_disks()["cell"])
        c = s.contacts
        self.assertEqual(len(c["i"]), 1)
        self.assertAlmostEqual(c["fn"][0], 1e4 * 0.01, places=9)
        self.assertEqual(c["delta"][0], 0.0)
        self.assertEqual(c["image"].shape, (1, 2))
        self.assertEqual(s.parameters["mu"], 0.5)
        self.assertEqual(s.parameters["kt"], 1e4)  # kt defaults to kn
        # integer arrays and lists are numbers too
        s2 = gp.State.from_arrays(positions=[[0, 0], [1, 0]], radii=[1, 1], cell=[[6, 0], [0, 6]])
        self.assertEqual(s2.n, 2)

    def test_load_save_roundtrip(self):
        s = gp.State.load(STATE)
        self.assertEqual(s.n, 200)
        info = s.info()
        self.assertAlmostEqual(info["stress_ratio"], 1.2, delta=0.01)
        self.assertLess(info["max_force_residual"], 1e-9)
        # the residuals of the positions, as `granprobe info --json` gives them
        cli = json.loads(subprocess.run([CLI, "info", STATE, "--json"], capture_output=True, text=True,
                                        check=True).stdout)
        self.assertEqual(info["reevaluated_residuals"], cli["reevaluated_residuals"])
        self.assertEqual(set(info["reevaluated_residuals"]), {"max_force", "max_moment", "max_stress"})
        self.assertEqual(s.positions.shape, (200, 2))
        self.assertEqual(s.radii.shape, (200,))
        self.assertTrue(np.all(s.radii > 0))
        self.assertGreater(np.count_nonzero(s.contacts["delta"]), 0)  # friction history
        with tempfile.TemporaryDirectory() as d:
            p = os.path.join(d, "copy.h5")
            s.save(p)
            back = gp.State.load(p)
            self.assertEqual(back.checksum, s.checksum)
            np.testing.assert_array_equal(back.positions, s.positions)
        # rebuilt from its own arrays: the same contacts, zero history
        r = gp.State.from_arrays(s.positions, s.radii, s.cell, **{k: s.parameters[k] for k in ("kn", "kt", "mu")})
        self.assertEqual(len(r.contacts["i"]), len(s.contacts["i"]))
        self.assertFalse(np.any(r.contacts["delta"]))


class AgreesWithTheCliTest(unittest.TestCase):
    def cli(self, *args):
        r = subprocess.run([CLI, *args], capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        return r.stdout

    def test_moduli(self):
        m = gp.moduli(gp.State.load(STATE))
        ref = json.loads(self.cli("moduli", STATE, "--json"))
        self.assertEqual(m["status"], "ok")
        for k in ("C11", "C12", "C22", "C33"):
            self.assertEqual(m[k], ref[k], k)  # bit-identical
        np.testing.assert_array_equal(m["C"], np.array(ref["C"]))
        self.assertEqual(m["C"].shape, (3, 3))

    def test_probe_path(self):
        s = gp.State.load(STATE)
        with tempfile.TemporaryDirectory() as d:
            csv = os.path.join(d, "dirs.csv")
            with open(csv, "w") as f:
                f.write("dsig1,dsig2,dsig3,label\n0.6,0.8,0,mine\n")
            out = os.path.join(d, "p.csv")
            self.cli("probe", STATE, "--set", "custom", "--directions", csv, "--amplitudes", "1:4", "-o", out,
                     "--quiet")
            ref = gp.read_probe_table(out, as_dataframe=False)
        t = gp.probe(s, directions=[[0.6, 0.8, 0.0]], labels=["mine"], amplitudes=[1, 2, 3, 4], state_id="p",
                     as_dataframe=False)
        r = t["records"]
        self.assertEqual(t["status"], "converged")
        self.assertEqual(len(r), 4)
        self.assertEqual(r.dtype.names[:5], ("state", "direction", "label", "alpha", "k"))
        self.assertEqual(list(r["label"]), ["mine"] * 4)
        for col in ("k", "dsig1", "dsig2", "deps1", "deps2", "deps3", "deps_p1", "deps_p2", "residual"):
            np.testing.assert_array_equal(r[col], ref[col], col)
        self.assertEqual(list(r["status"]), list(ref["status"]))
        np.testing.assert_allclose(t["stress0"][1] / t["stress0"][0], 1.2, atol=0.01)

    def test_estimators_on_a_probe_set(self):
        t = gp.probe(gp.State.load(STATE), set="inplane", amplitudes=[1, 2], as_dataframe=False)
        self.assertEqual(t["n_directions"], 12)
        f = gp.flow_rule(t["records"])
        self.assertGreaterEqual(f["n_records"], 2)
        self.assertTrue(0 <= f["alpha_pfd"] < 360)
        # the same from the plain arrays of the converged records
        r = t["records"][t["records"]["status"] == "converged"]
        g = gp.flow_rule(np.column_stack([r["deps_p1"], r["deps_p2"]]))
        self.assertEqual(f["alpha_pfd"], g["alpha_pfd"])
        y = gp.yield_normal(t["records"])
        self.assertTrue(0 <= y["alpha_nyc"] < 360)
        self.assertEqual(len(y["amplitude"]), 2)


class CampaignTest(unittest.TestCase):
    def test_campaign_writes_the_tables_of_probe(self):
        with tempfile.TemporaryDirectory() as d:
            seen = []
            c = gp.campaign([STATE], os.path.join(d, "c"), sets=["shear"], amplitudes=[1, 2], workers=1,
                            progress=lambda done, total, failed: seen.append((done, total, failed)))
            self.assertEqual(c["status"], "success", c)
            self.assertEqual(c["n_tasks"], 2)
            self.assertEqual(seen[-1], (2, 2, 0))
            self.assertIn("probes.csv", c["files"])
            table = gp.read_probe_table(os.path.join(d, "c", "probes.csv"), as_dataframe=False)
        t = gp.probe(gp.State.load(STATE), set="shear", amplitudes=[1, 2], as_dataframe=False)["records"]
        self.assertEqual(len(table), len(t))
        # the first direction starts from a fresh solver in both: the same bits; the second one
        # reuses the probe's solver (its symbolic analysis), the campaign's task builds its own
        first = t["direction"] == 0
        for col in ("deps1", "deps2", "deps3", "deps_p3"):
            np.testing.assert_array_equal(table[col][first], t[col][first], col)
            np.testing.assert_allclose(table[col], t[col], rtol=1e-6, atol=1e-14, err_msg=col)


class BadArgumentsTest(unittest.TestCase):
    def assertNames(self, name, fn, *args, **kwargs):
        with self.assertRaises(ValueError) as e:
            fn(*args, **kwargs)
        self.assertIn(name, str(e.exception))

    def test_from_arrays(self):
        a = two_disks()
        self.assertNames("positions", gp.State.from_arrays, np.zeros((2, 3)), a["radii"], a["cell"])
        self.assertNames("positions", gp.State.from_arrays, np.zeros(4), a["radii"], a["cell"])
        self.assertNames("positions", gp.State.from_arrays, np.array([[0, np.nan], [1, 0]]), a["radii"], a["cell"])
        self.assertNames("positions", gp.State.from_arrays, np.array([["a", "b"], ["c", "d"]]), a["radii"],
                         a["cell"])
        self.assertNames("positions", gp.State.from_arrays, a["positions"].astype(complex), a["radii"], a["cell"])
        self.assertNames("positions", gp.State.from_arrays, "nonsense", a["radii"], a["cell"])
        self.assertNames("radii", gp.State.from_arrays, a["positions"], np.array([0.5, -0.5]), a["cell"])
        self.assertNames("radii", gp.State.from_arrays, a["positions"], np.array([0.5, 0.0]), a["cell"])
        self.assertNames("radii", gp.State.from_arrays, a["positions"], np.array([0.5, np.inf]), a["cell"])
        self.assertNames("radii", gp.State.from_arrays, a["positions"], np.array([0.5]), a["cell"])
        self.assertNames("radii", gp.State.from_arrays, a["positions"], np.ones((2, 1)), a["cell"])
        self.assertNames("cell", gp.State.from_arrays, a["positions"], a["radii"], np.eye(3))
        self.assertNames("cell", gp.State.from_arrays, a["positions"], a["radii"], np.zeros((2, 2)))
        self.assertNames("cell", gp.State.from_arrays, a["positions"], a["radii"], [[1, 0], [0, np.nan]])
        self.assertNames("kn", gp.State.from_arrays, **a, kn=-1.0)
        self.assertNames("kn", gp.State.from_arrays, **a, kn=float("nan"))
        self.assertNames("mu", gp.State.from_arrays, **a, mu=-0.1)

    def test_files_options_and_names(self):
        s = gp.State.load(STATE)
        self.assertNames("missing.h5", gp.State.load, "missing.h5")
        self.assertNames("base", gp.probe, s, set="inplane", base=-1.0)
        self.assertNames("amplitudes", gp.probe, s, set="inplane", amplitudes=[1, np.nan])
        self.assertNames("amplitudes", gp.probe, s, set="inplane", amplitudes=[-1, 2])
        self.assertNames("directions", gp.probe, s, directions=np.zeros((1, 2)))
        self.assertNames("directions", gp.probe, s, directions=[[0, 0, 0]])
        self.assertNames("directions", gp.probe, s, directions=[[np.nan, 1, 0]])
        self.assertNames("labels", gp.probe, s, directions=[[1, 0, 0]], labels=["a", "b"])
        self.assertNames("set", gp.probe, s)
        self.assertNames("nosuchset", gp.probe, s, set="nosuchset")
        self.assertNames("newton", gp.probe, s, set="inplane", solver="newton")
        self.assertNames("stress", gp.equilibrate, s, stress=[1, 2])
        self.assertNames("lammps", gp.equilibrate, s, engine="lammps")
        self.assertNames("tol", gp.equilibrate, s, tol=-1.0)
        self.assertNames("stops", gp.biaxial, s, stops=[1.2, np.nan])
        self.assertNames("plastic", gp.flow_rule, np.zeros((3, 3)))
        self.assertNames("plastic", gp.flow_rule, np.zeros(3))
        self.assertNames("records", gp.yield_normal, np.zeros(3))
        with self.assertRaises(ValueError):
            gp.assemble(n=0)
        # a state that is not in equilibrium is refused (the CLI's message), unless polish=True
        loose = gp.State.from_arrays(s.positions + 1e-3, s.radii, s.cell)
        with self.assertRaises(ValueError) as e:
            gp.probe(loose, set="shear", amplitudes=[1])
        self.assertIn("equilibrium", str(e.exception))

    def test_no_crash_in_a_subprocess(self):
        # The same bad calls in a fresh interpreter: it must exit normally (no signal, no abort).
        code = r"""
import numpy as np, granprobe as gp
bad = [lambda: gp.State.from_arrays(np.zeros((0, 2)), np.zeros(0), np.eye(2)),
       lambda: gp.State.from_arrays(np.zeros((3, 2)), [1, 1, 1], np.eye(2) * 1e-300),
       lambda: gp.State.from_arrays(np.full((2, 2), 1e308), [1, 1], np.eye(2)),
       lambda: gp.State.from_arrays(np.zeros((2, 2), dtype=object), [1, 1], np.eye(2)),
       lambda: gp.State.from_arrays(np.zeros((2, 2, 2)), [1, 1], np.eye(2)),
       lambda: gp.moduli(gp.State()),
       lambda: gp.probe(gp.State(), set="inplane"),
       lambda: gp.equilibrate(gp.State(), max_steps=10),
       lambda: gp.flow_rule([[1, 0]]),
       lambda: gp.yield_normal(alpha=[0, 1], magnitude=[1], group=[0, 0]),
       lambda: gp.fit_through_origin([1, 2], [1], 1e3),
       lambda: gp.read_probe_table("/nonexistent/p.csv")]
for f in bad:
    try:
        f()
    except (ValueError, RuntimeError) as e:
        print(type(e).__name__, str(e)[:80])
print("survived")
"""
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
        self.assertEqual(r.returncode, 0, r.stdout + r.stderr)
        self.assertIn("survived", r.stdout)
        self.assertEqual(r.stdout.count("Error "), 12, r.stdout)


class CallbacksAndGilTest(unittest.TestCase):
    def test_progress_and_exceptions_from_callbacks(self):
        s = gp.State.load(STATE)
        seen = []
        t = gp.probe(s, set="shear", amplitudes=[1], progress=seen.append, as_dataframe=False)
        self.assertEqual([p["direction"] for p in seen], [0, 1])
        self.assertEqual(seen[0]["n_directions"], 2)
        self.assertEqual(t["n_directions"], 2)

        def stop(p):
            raise KeyError("stop here")
        with self.assertRaises(KeyError):
            gp.probe(s, set="shear", amplitudes=[1], progress=stop)
        steps = []

        def stop_equilibrate(p):
            steps.append(p["step"])
            if len(steps) == 3:
                raise KeyboardInterrupt
        with self.assertRaises(KeyboardInterrupt):
            gp.equilibrate(gp.State.from_arrays(s.positions, s.radii, s.cell), tol=1e-10, max_steps=10**6,
                           progress=stop_equilibrate)
        self.assertEqual(len(steps), 3)

    def test_the_gil_is_released_during_a_solve(self):
        s = gp.State.load(STATE)
        ticks = []
        done = threading.Event()

        def tick():
            while not done.is_set():
                ticks.append(time.monotonic())
                time.sleep(0.001)
        th = threading.Thread(target=tick)
        th.start()
        t0 = time.monotonic()
        gp.probe(s, set="inplane", amplitudes=list(range(1, 13)))  # long enough to tick through
        t1 = time.monotonic()
        done.set()
        th.join()
        during = [x for x in ticks if t0 < x < t1]
        # with the GIL held by the solve, the thread could not tick at all until it returned
        self.assertGreater(t1 - t0, 0.05)
        self.assertGreater(len(during), 10, (len(during), t1 - t0))


if __name__ == "__main__":
    unittest.main()
