// The `import`, `info` and `export` commands end to end: a hexagonal lattice imported from CSV
// has z = 6 and the analytic stress √3·K_N·h_c/a; exports hold the state; every bad input
// exits with code 2, one line on stderr naming the problem, and leaves no file behind.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <sstream>

#include "src/io/state_file.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

using testing::Slurp;

namespace fs = std::filesystem;

std::vector<std::string> Listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// CSV with the columns in a scrambled order plus an ignored one, 17 significant digits.
void WriteDiskCsv(const State& st, const std::string& path, const Vec2& offset = Vec2::Zero()) {
  std::ofstream out(path);
  out.precision(17);
  out << "# a comment line\nid, r, y, x, color\n";
  for (int i = 0; i < st.NumDisks(); ++i) {
    const Vec2 r = st.Position(i) + offset;
    out << i << ", " << st.radius[i] << ", " << r[1] << ", " << r[0] << ", red\n";
  }
}

std::string Num(double x) {
  std::ostringstream o;
  o.precision(17);
  o << x;
  return o.str();
}

std::string Q(const std::string& s) { return "'" + s + "'"; }

// Hexagonal lattice, κ = 10³: 8 × 8 disks of radius 0.5, overlap h_c = 10⁻³.
struct Hex {
  Parameters params;
  State st;
  double a, hc = 1e-3, radius = 0.5;
  Hex() {
    params.kn = 1e3;
    params.kt = 1e3;
    st = testing::HexagonalLattice(8, 8, radius, hc, params);
    a = 2 * radius - hc;
  }
  std::string CellArg() const { return Num(st.cell.h()(0, 0)) + "," + Num(st.cell.h()(1, 1)); }
};

TEST(CliIo, HexagonalLatticeImportAndInfo) {
  const std::string dir = testing::TempDir("cli_hex");
  Hex hex;
  WriteDiskCsv(hex.st, dir + "/hex.csv");
  auto r = testing::RunCli("import " + Q(dir + "/hex.csv") + " --cell " + hex.CellArg() +
                           " --kn 1000 -o " + Q(dir + "/hex.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(Listing(dir), (std::vector<std::string>{"hex.csv", "hex.h5"}));

  const State st = ReadState(dir + "/hex.h5");
  EXPECT_EQ(st.NumDisks(), 64);
  EXPECT_EQ(st.params.kt, 1e3);  // K_T defaults to K_N
  for (const Contact& c : st.contacts) EXPECT_EQ(c.delta, 0.0);
  for (int a = 0; a < 3; ++a) EXPECT_TRUE(st.control.IsStressControlled(a));
  EXPECT_EQ(st.control.value[0], 1.0);
  EXPECT_EQ(st.control.value[2], 0.0);

  r = testing::RunCli("info " + Q(dir + "/hex.h5") + " --json");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  // Analytic: 3 contacts per disk, F_N = K_N h_c, Σ n⊗n = (3/2)·I, area per disk a²√3/2.
  const double fn = hex.params.kn * hex.hc;
  const double sigma = std::sqrt(3.0) * fn / hex.a;
  const double phi =
      std::numbers::pi * hex.radius * hex.radius / (hex.a * hex.a * std::sqrt(3.0) / 2);
  std::cout << "z = " << j["z"] << ", z_backbone = " << j["z_backbone"] << "\n"
            << "stress = " << j["stress"] << ", analytic σ11 = σ22 = " << sigma << "\n"
            << "solid fraction = " << j["solid_fraction"] << ", analytic " << phi << "\n"
            << "max force residual = " << j["max_force_residual"] << "\n";
  EXPECT_EQ(j["n"], 64);
  EXPECT_EQ(j["n_rattlers"], 0);
  EXPECT_DOUBLE_EQ(j["z"].get<double>(), 6.0);
  EXPECT_DOUBLE_EQ(j["z_backbone"].get<double>(), 6.0);
  EXPECT_NEAR(j["stress"][0].get<double>() / sigma, 1.0, 1e-9);
  EXPECT_NEAR(j["stress"][1].get<double>() / sigma, 1.0, 1e-9);
  EXPECT_NEAR(j["stress"][2].get<double>() / sigma, 0.0, 1e-9);
  EXPECT_NEAR(j["stress_ratio"].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(j["q_over_p"].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(j["solid_fraction"].get<double>() / phi, 1.0, 1e-12);
  EXPECT_LT(j["max_force_residual"].get<double>(), 1e-9 * fn);
  EXPECT_LT(j["max_moment_residual"].get<double>(), 1e-12);
  EXPECT_EQ(j["sliding_fraction"].get<double>(), 0.0);
  EXPECT_EQ(j["kappa"].get<double>(), 1e3);
  EXPECT_EQ(j["mu"].get<double>(), 0.3);
  EXPECT_EQ(j["schema_version"].get<int>(), kStateSchemaVersion);
  for (const char* key :
       {"n", "n_rattlers", "solid_fraction", "z", "z_backbone", "stress", "stress_ratio",
        "max_force_residual", "max_moment_residual", "sliding_fraction", "kappa", "mu"})
    EXPECT_TRUE(j.contains(key)) << key;

  r = testing::RunCli("info " + Q(dir + "/hex.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::cout << r.out;
  EXPECT_NE(r.out.find("N = 64"), std::string::npos);
  EXPECT_NE(r.out.find("z = 6"), std::string::npos);
}

TEST(CliIo, ImportWrapsPositionsIntoAShearedCell) {
  const std::string dir = testing::TempDir("cli_wrap");
  Hex hex;
  // The same lattice shifted by whole cell vectors of a sheared cell h = [[Lx, h12], [0, Ly]]
  // with h12 = 2a: the periodic lattice is unchanged, positions land outside the cell.
  const double lx = hex.st.cell.h()(0, 0), ly = hex.st.cell.h()(1, 1), h12 = 2 * hex.a;
  const Cell sheared = Cell::FromLengths(lx, ly, h12);
  const Vec2 offset = -2.0 * sheared.h().col(0) + 3.0 * sheared.h().col(1);
  WriteDiskCsv(hex.st, dir + "/far.csv", offset);
  const auto r =
      testing::RunCli("import " + Q(dir + "/far.csv") + " --cell " + Num(lx) + "," + Num(ly) + "," +
                      Num(h12) + " --kn 1000 --mu 0.5 -o " + Q(dir + "/far.h5"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const State st = ReadState(dir + "/far.h5");
  EXPECT_EQ(st.params.mu, 0.5);
  EXPECT_EQ(st.cell.h()(0, 1), h12);
  double worst = 0;
  for (int i = 0; i < st.NumDisks(); ++i) {
    for (int a = 0; a < 2; ++a) {
      EXPECT_GE(st.s[i][a], 0.0);
      EXPECT_LT(st.s[i][a], 1.0);
    }
    // Same point modulo the lattice: the reduced difference is an integer vector.
    const Vec2 ds = sheared.ToReduced(st.Position(i) - hex.st.Position(i) - offset);
    worst = std::max(worst, (ds - ds.array().round().matrix()).norm());
  }
  std::cout << "worst distance from a lattice translate (reduced) = " << worst << "\n";
  EXPECT_LT(worst, 1e-12);
  EXPECT_EQ(st.contacts.size(), 3u * 64);  // still z = 6 in the sheared description
}

TEST(CliIo, ExportFormats) {
  const std::string dir = testing::TempDir("cli_export");
  Hex hex;
  WriteDiskCsv(hex.st, dir + "/hex.csv");
  ASSERT_EQ(testing::RunCli("import " + Q(dir + "/hex.csv") + " --cell " + hex.CellArg() +
                            " --kn 1000 -o " + Q(dir + "/hex.h5"))
                .exit_code,
            0);
  const State st = ReadState(dir + "/hex.h5");
  const int n = st.NumDisks(), m = static_cast<int>(st.contacts.size());

  auto r =
      testing::RunCli("export " + Q(dir + "/hex.h5") + " --format csv -o " + Q(dir + "/d.csv"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  {
    std::istringstream in(Slurp(dir + "/d.csv"));
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "x,y,r,theta,vx,vy,omega");
    int rows = 0;
    double worst = 0;
    while (std::getline(in, line)) {
      double x, y, rr;
      char c;
      std::istringstream ls(line);
      ls >> x >> c >> y >> c >> rr;
      worst = std::max(worst, (Vec2(x, y) - st.Position(rows)).norm());
      EXPECT_EQ(rr, st.radius[rows]);
      ++rows;
    }
    EXPECT_EQ(rows, n);
    EXPECT_EQ(worst, 0.0);  // 17 digits: exact
  }

  r = testing::RunCli("export " + Q(dir + "/hex.h5") + " --format vtk -o " + Q(dir + "/d.vtk"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  {
    const std::string vtk = Slurp(dir + "/d.vtk");
    EXPECT_EQ(vtk.rfind("# vtk DataFile Version 3.0\n", 0), 0u);
    EXPECT_NE(vtk.find("DATASET POLYDATA"), std::string::npos);
    EXPECT_NE(vtk.find("VERTICES " + std::to_string(n) + " " + std::to_string(2 * n)),
              std::string::npos);
    EXPECT_NE(vtk.find("LINES " + std::to_string(m) + " " + std::to_string(3 * m)),
              std::string::npos);
    EXPECT_NE(vtk.find("CELL_DATA " + std::to_string(n + m)), std::string::npos);
    for (const char* name :
         {"SCALARS radius", "VECTORS velocity", "SCALARS normal_force", "SCALARS tangential_force"})
      EXPECT_NE(vtk.find(name), std::string::npos) << name;
    // Contacts across the boundary end on image points; count them independently.
    int crossing = 0;
    for (const Contact& c : st.contacts)
      if ((st.Position(c.i) + st.Branch(c) - st.Position(c.j)).norm() > 1e-6) ++crossing;
    std::cout << m << " contacts, " << crossing << " cross the periodic boundary\n";
    EXPECT_GT(crossing, 0);
    EXPECT_NE(vtk.find("POINTS " + std::to_string(n + crossing) + " double"), std::string::npos);
  }

  r = testing::RunCli("export " + Q(dir + "/hex.h5") + " --format lammps -o " + Q(dir + "/d.data"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  {
    std::istringstream in(Slurp(dir + "/d.data"));
    std::string line;
    int atoms = -1;
    bool in_atoms = false;
    int rows = 0;
    while (std::getline(in, line)) {
      if (line.find(" atoms") != std::string::npos && atoms < 0) atoms = std::stoi(line);
      if (line.rfind("Atoms", 0) == 0) {
        in_atoms = true;
        std::getline(in, line);  // blank
        continue;
      }
      if (line.rfind("Velocities", 0) == 0) in_atoms = false;
      if (in_atoms && !line.empty()) {
        int id, type;
        double diameter, density;
        std::istringstream(line) >> id >> type >> diameter >> density;
        // LAMMPS mass = density·(π/6)·diameter³ must be the disk mass ρπR².
        const double mass = density * std::numbers::pi / 6 * std::pow(diameter, 3);
        EXPECT_NEAR(mass, st.Mass(id - 1), 1e-14);
        ++rows;
      }
    }
    EXPECT_EQ(atoms, n);
    EXPECT_EQ(rows, n);
  }
  EXPECT_EQ(Listing(dir),
            (std::vector<std::string>{"d.csv", "d.data", "d.vtk", "hex.csv", "hex.h5"}));
}

// Bad input: exit code 2, exactly one line on stderr containing `fragment`, nothing written,
// and the pre-existing output file untouched.
TEST(CliIo, BadInputFailsCleanly) {
  const std::string dir = testing::TempDir("cli_bad");
  Hex hex;
  const std::string csv = dir + "/hex.csv";
  WriteDiskCsv(hex.st, csv);
  WriteState(hex.st, dir + "/good.h5");
  std::ofstream(dir + "/text.h5") << "this is not HDF5\n";
  fs::copy_file(dir + "/good.h5", dir + "/trunc.h5");
  fs::resize_file(dir + "/trunc.h5", fs::file_size(dir + "/good.h5") / 2);
  // WriteState refuses a NaN: it is put into a copy of a good file.
  fs::copy_file(dir + "/good.h5", dir + "/nan.h5");
  testing::SetDatasetElement(dir + "/nan.h5", "/disks/s", 2 * 7 + 1, std::nan(""));
  auto write = [&](const std::string& name, const std::string& text) {
    std::ofstream(dir + "/" + name) << text;
  };
  write("nan.csv", "x,y,r\n1,1,0.5\n2,nan,0.5\n");
  write("nocol.csv", "x,y,radius\n1,1,0.5\n");
  write("badnum.csv", "x,y,r\n1,1,0.5\n\n2,2.5x,0.5\n");
  write("count.csv", "x,y,r\n1,1,0.5\n2,2\n");
  write("negr.csv", "r,x,y\n0.5,1,1\n-0.5,2,2\n");
  write("empty.csv", "");
  const std::string out = dir + "/existing.out";
  write("existing.out", "precious\n");
  const std::string cell = " --cell " + hex.CellArg();
  const std::string to = " -o " + Q(out);

  struct Case {
    std::string args, fragment;
  };
  const std::vector<Case> cases = {
      {"info " + Q(dir + "/missing.h5"), "no such file"},
      {"info " + Q(dir + "/text.h5"), "not an HDF5 file"},
      {"info " + Q(dir + "/trunc.h5"), "truncated"},
      {"info " + Q(dir + "/nan.h5"), "/disks/s holds a non-finite value at row 7, column 1"},
      {"info " + Q(dir + "/good.h5") + " --bogus", "--bogus"},
      {"info", "state is required"},
      {"export " + Q(dir + "/trunc.h5") + " --format csv" + to, "truncated"},
      {"export " + Q(dir + "/nan.h5") + " --format vtk" + to, "non-finite"},
      {"export " + Q(dir + "/good.h5") + " --format pdf" + to, "--format 'pdf'"},
      {"export " + Q(dir + "/good.h5") + to, "--format is required"},
      {"export " + Q(dir + "/good.h5") + " --format csv -o " + Q(dir + "/no/dir/x.csv"),
       "-o " + dir + "/no/dir/x.csv: folder " + dir + "/no/dir does not exist"},
      {"import " + Q(dir + "/nan.csv") + cell + to, "nan.csv:3: column 'y': 'nan' is not finite"},
      {"import " + Q(dir + "/nocol.csv") + cell + to, "no column 'r'"},
      {"import " + Q(dir + "/badnum.csv") + cell + to, "badnum.csv:4: column 'y': cannot parse"},
      {"import " + Q(dir + "/count.csv") + cell + to, "count.csv:3: expected 3 columns, got 2"},
      {"import " + Q(dir + "/negr.csv") + cell + to, "negr.csv:3: radius r = -0.5 must be > 0"},
      {"import " + Q(dir + "/empty.csv") + cell + to, "empty CSV file"},
      {"import " + Q(dir + "/missing.csv") + cell + to, "cannot open"},
      {"import " + Q(csv) + " --cell 5" + to, "--cell '5': expected Lx,Ly"},
      {"import " + Q(csv) + " --cell 5,0" + to, "Ly must be finite and > 0"},
      {"import " + Q(csv) + " --cell -5,5" + to, "Lx must be finite and > 0"},
      {"import " + Q(csv) + " --cell 5,5,1,1" + to, "--cell"},
      {"import " + Q(csv) + " --cell 5,abc" + to, "cannot parse 'abc'"},
      {"import " + Q(csv) + to, "--cell is required"},
      {"import " + Q(csv) + cell + " --mu -1" + to, "mu = -1"},
      {"import " + Q(csv) + cell + " --kn 0" + to, "kn = 0"},
      {"import " + Q(csv) + cell + " --kt nan" + to, "kt = nan"},
      {"import " + Q(csv) + cell + " --kn abc" + to, "--kn"},
      {"import " + Q(csv) + cell + " --frobnicate 3" + to, "--frobnicate"},
  };
  const auto before = Listing(dir);
  for (const Case& c : cases) {
    const auto r = testing::RunCli(c.args);
    std::cout << "granprobe " << c.args.substr(0, c.args.find(' ')) << " ... -> " << r.exit_code
              << ": " << r.err;
    EXPECT_EQ(r.exit_code, 2) << c.args;
    EXPECT_NE(r.err.find(c.fragment), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << c.args << "\n" << r.err;
    EXPECT_EQ(Listing(dir), before) << c.args;
    EXPECT_EQ(Slurp(out), "precious\n") << c.args;
  }
}

}  // namespace
}  // namespace granprobe
