"""bench/honest_ratio.py (issue 12's honest ratio), under ctest (python_module) on the
fixture's 200-disk state (GRANPROBE_TEST_STATE) with the CLI (GRANPROBE_CLI):
- one call runs the reference, the quasistatic and the explicit runs, and prints one table row
  each and the two ratio lines;
- a quasistatic run repeated at the reference's tolerance is 0.000 % off it (the same bits),
  so it is the fastest within the accuracy only if it is faster, and a target jump to 10⁻⁴ is
  the fastest 10⁻⁴ run;
- a bad argument or a missing state exits with 2 and one message, without a table.
"""
import os
import re
import subprocess
import sys
import tempfile
import unittest

STATE = os.environ.get("GRANPROBE_TEST_STATE", "")
CLI = os.environ.get("GRANPROBE_CLI", "")
SCRIPT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench", "honest_ratio.py")


@unittest.skipUnless(STATE and CLI, "needs GRANPROBE_TEST_STATE and GRANPROBE_CLI (ctest sets them)")
class HonestRatio(unittest.TestCase):
    def run_script(self, *args):
        return subprocess.run([sys.executable, SCRIPT, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, timeout=600)

    def test_table_and_ratios(self):
        with tempfile.TemporaryDirectory() as out:
            p = self.run_script(CLI, STATE, "--amplitudes", "1:2", "--qs-tols", "1e-9,1e-4", "--dem",
                                "0:1e-4,200:1e-6", "-o", out)
            self.assertEqual(p.returncode, 0, p.stderr)
            rows = [l for l in p.stdout.splitlines() if l.startswith("| quasistatic") or l.startswith("| dem")]
            self.assertEqual(len(rows), 5, p.stdout)
            self.assertIn("| quasistatic | tol 1e-09 | reference |", rows[0])
            self.assertIn("| quasistatic | tol 1e-09 | 0.000 % (k = ", rows[1])
            for r in rows:
                self.assertRegex(r, r"\| [0-9]+\.[0-9]{2} \|$")
            self.assertRegex(p.stdout, r"fastest dem 1e-4 run \(jump, tol 0\.0001, [0-9.]+ % off\)")
            self.assertRegex(p.stdout, r"equal accuracy \(0\.5 %\): ")
            self.assertTrue(os.path.isfile(os.path.join(out, "dem_200_1e-06.csv")))

    def test_bad_input(self):
        for args, what in [((CLI, STATE + ".missing"), "no such file"),
                           ((CLI, STATE, "--dem", "ramp:1e-4"), "RAMP:TOL"),
                           ((CLI, STATE, "--qs-tols", "-1"), "positive"),
                           ((CLI, STATE, "--accuracy", "2"), "--accuracy")]:
            p = self.run_script(*args)
            self.assertEqual(p.returncode, 2, (args, p.stderr))
            self.assertIn(what, p.stderr)
            self.assertEqual(len(re.findall("error:", p.stderr)), 1, p.stderr)
            self.assertNotIn("| engine |", p.stdout)


if __name__ == "__main__":
    unittest.main()
