// HDF5 state files: bit-exact round trip of every field, atomic writes, and a clear InputError
// for every kind of bad file (missing, not HDF5, truncated, wrong schema, wrong shape, NaN).
#include "src/io/state_file.h"

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>

#include "src/model/error.h"
#include "tests/test_util.h"

namespace granprobe {
namespace {

namespace fs = std::filesystem;

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }
bool SameBits(const Vec2& a, const Vec2& b) { return SameBits(a[0], b[0]) && SameBits(a[1], b[1]); }
bool SameBits(const Mat2& a, const Mat2& b) {
  return std::memcmp(a.data(), b.data(), sizeof(double) * 4) == 0;
}

// A state where every field holds a non-trivial value (sheared cell, mixed control, history,
// extra data with awkward doubles).
State RichState() {
  Parameters p;
  p.kn = 1234.5678;
  p.kt = 987.654321;
  p.mu = 0.3;
  p.zeta = 0.123456789;
  p.density = 1.1;
  p.pressure = 0.7;
  State st = testing::RandomGas(60, 0.5, 7, p);
  Mat2 h;
  h << st.cell.h()(0, 0), 0.37 * st.cell.h()(0, 0), 0.011, st.cell.h()(1, 1) * 1.0000001;
  st.cell = Cell(h);
  Mat2 h0;
  h0 << 10.0 / 3.0, 0.1, -0.2, std::sqrt(11.0);
  st.reference_cell = Cell(h0);
  std::mt19937_64 rng(42);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < st.NumDisks(); ++i) {
    st.theta[i] = 100 * u(rng);
    st.v[i] = Vec2(u(rng), u(rng) * 1e-300);
    st.omega[i] = u(rng) / 3;
  }
  // Contacts with arbitrary history (the file does not care about geometry).
  for (int c = 0; c < 25; ++c) {
    Contact ct;
    ct.i = c % st.NumDisks();
    ct.j = (c * 7 + 3) % st.NumDisks();
    if (ct.j == ct.i) ct.j = (ct.i + 1) % st.NumDisks();
    ct.k = Int2(c % 3 - 1, -(c % 2));
    ct.delta = u(rng) * 1e-5;
    ct.fn = std::abs(u(rng)) * 10;
    ct.ft = u(rng);
    ct.sliding = c % 3 == 0;
    st.contacts.push_back(ct);
  }
  st.cell_rate << 1e-5, -2e-7, 3e-9, -0.0;
  st.control.mode = {ControlMode::kStress, ControlMode::kStrainRate, ControlMode::kStress};
  st.control.value = {1.0 / 3.0, 2.5e-6, -0.0};
  st.time = std::nextafter(12345.678, 1e9);
  st.step = 1234567890123LL;
  st.provenance.command = "granprobe assemble -o \"iso.h5\" --n 60 # κ = 10⁴";
  st.provenance.version = "0.1.0";
  st.provenance.seed = (1ULL << 63) + 5;
  st.provenance.created = "";  // empty strings survive too
  st.extra["dem_force"] = {0.1, -0.0, std::numeric_limits<double>::denorm_min(),
                           std::numeric_limits<double>::max(), 1.0 / 7.0};
  st.extra["empty"] = {};
  st.extra["rng state"] = {3.0};
  return st;
}

void ExpectBitIdentical(const State& a, const State& b) {
  EXPECT_TRUE(SameBits(a.params.kn, b.params.kn));
  EXPECT_TRUE(SameBits(a.params.kt, b.params.kt));
  EXPECT_TRUE(SameBits(a.params.mu, b.params.mu));
  EXPECT_TRUE(SameBits(a.params.zeta, b.params.zeta));
  EXPECT_TRUE(SameBits(a.params.density, b.params.density));
  EXPECT_TRUE(SameBits(a.params.pressure, b.params.pressure));
  EXPECT_TRUE(SameBits(a.cell.h(), b.cell.h()));
  EXPECT_TRUE(SameBits(a.reference_cell.h(), b.reference_cell.h()));
  EXPECT_TRUE(SameBits(a.cell_rate, b.cell_rate));
  ASSERT_EQ(a.NumDisks(), b.NumDisks());
  for (int i = 0; i < a.NumDisks(); ++i) {
    EXPECT_TRUE(SameBits(a.radius[i], b.radius[i])) << "radius " << i;
    EXPECT_TRUE(SameBits(a.s[i], b.s[i])) << "s " << i;
    EXPECT_TRUE(SameBits(a.theta[i], b.theta[i])) << "theta " << i;
    EXPECT_TRUE(SameBits(a.v[i], b.v[i])) << "v " << i;
    EXPECT_TRUE(SameBits(a.omega[i], b.omega[i])) << "omega " << i;
  }
  ASSERT_EQ(a.contacts.size(), b.contacts.size());
  for (size_t c = 0; c < a.contacts.size(); ++c) {
    const Contact &x = a.contacts[c], &y = b.contacts[c];
    EXPECT_EQ(x.i, y.i);
    EXPECT_EQ(x.j, y.j);
    EXPECT_EQ(x.k, y.k);
    EXPECT_TRUE(SameBits(x.delta, y.delta)) << "delta " << c;
    EXPECT_TRUE(SameBits(x.fn, y.fn)) << "fn " << c;
    EXPECT_TRUE(SameBits(x.ft, y.ft)) << "ft " << c;
    EXPECT_EQ(x.sliding, y.sliding) << "sliding " << c;
  }
  EXPECT_EQ(a.control.mode, b.control.mode);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(SameBits(a.control.value[k], b.control.value[k]));
  EXPECT_TRUE(SameBits(a.time, b.time));
  EXPECT_EQ(a.step, b.step);
  EXPECT_EQ(a.provenance.command, b.provenance.command);
  EXPECT_EQ(a.provenance.version, b.provenance.version);
  EXPECT_EQ(a.provenance.seed, b.provenance.seed);
  EXPECT_EQ(a.provenance.created, b.provenance.created);
  ASSERT_EQ(a.extra.size(), b.extra.size());
  for (const auto& [name, values] : a.extra) {
    ASSERT_TRUE(b.extra.count(name)) << name;
    const auto& w = b.extra.at(name);
    ASSERT_EQ(values.size(), w.size()) << name;
    EXPECT_EQ(0, values.empty() ? 0 : std::memcmp(values.data(), w.data(), 8 * values.size()))
        << name;
  }
}

std::vector<std::string> Listing(const std::string& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

// Expects ReadState(path) to throw an InputError whose message contains every fragment.
void ExpectReadError(const std::string& path, const std::vector<std::string>& fragments) {
  try {
    ReadState(path);
    ADD_FAILURE() << "ReadState(" << path << ") did not throw";
  } catch (const InputError& e) {
    const std::string msg = e.what();
    std::cout << "  message: " << msg << "\n";
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const auto& f : fragments) EXPECT_NE(msg.find(f), std::string::npos) << msg;
  }
}

TEST(StateFile, RoundTripIsBitExact) {
  const std::string dir = testing::TempDir("state_round_trip");
  const State st = RichState();
  const std::string path = dir + "/rich.h5";
  WriteState(st, path);
  const State back = ReadState(path);
  ExpectBitIdentical(st, back);
  // And again through a second file: the write is a function of the state alone.
  WriteState(back, dir + "/rich2.h5");
  ExpectBitIdentical(st, ReadState(dir + "/rich2.h5"));
  EXPECT_EQ(Listing(dir), (std::vector<std::string>{"rich.h5", "rich2.h5"}));
}

TEST(StateFile, RoundTripWithoutContactsOrExtra) {
  const std::string dir = testing::TempDir("state_round_trip_empty");
  State st = testing::RandomGas(10, 0.3, 1, Parameters{});
  st.contacts.clear();
  st.extra.clear();
  WriteState(st, dir + "/gas.h5");
  const State back = ReadState(dir + "/gas.h5");
  EXPECT_TRUE(back.contacts.empty());
  EXPECT_TRUE(back.extra.empty());
  ExpectBitIdentical(st, back);
}

TEST(StateFile, SchemaAttributes) {
  const std::string dir = testing::TempDir("state_schema");
  WriteState(RichState(), dir + "/s.h5");
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen((dir + "/s.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  int version = -1;
  const hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
  ASSERT_GE(a, 0);
  H5Aread(a, H5T_NATIVE_INT, &version);
  H5Aclose(a);
  EXPECT_EQ(version, kStateSchemaVersion);
  for (const char* name : {"/parameters/kn", "/cell/h", "/disks/s", "/contacts/k", "/control/mode",
                           "/time", "/step", "/extra/dem_force"})
    EXPECT_GT(H5Lexists(f, name, H5P_DEFAULT), 0) << name;
  // Doubles are stored as 64-bit IEEE.
  const hid_t d = H5Dopen2(f, "/disks/s", H5P_DEFAULT);
  const hid_t t = H5Dget_type(d);
  EXPECT_EQ(H5Tget_class(t), H5T_FLOAT);
  EXPECT_EQ(H5Tget_size(t), 8u);
  H5Tclose(t);
  H5Dclose(d);
  H5Fclose(f);
}

TEST(StateFile, MissingFile) {
  const std::string dir = testing::TempDir("state_missing");
  ExpectReadError(dir + "/nothere.h5", {"no such file"});
}

TEST(StateFile, NotHdf5) {
  const std::string dir = testing::TempDir("state_not_hdf5");
  std::ofstream(dir + "/text.h5") << "x,y,r\n1,2,3\n";
  ExpectReadError(dir + "/text.h5", {"not an HDF5 file"});
}

TEST(StateFile, Truncated) {
  const std::string dir = testing::TempDir("state_truncated");
  WriteState(RichState(), dir + "/full.h5");
  const auto size = fs::file_size(dir + "/full.h5");
  for (double keep : {0.3, 0.6, 0.95}) {
    const std::string cut = dir + "/cut" + std::to_string(static_cast<int>(keep * 100)) + ".h5";
    fs::copy_file(dir + "/full.h5", cut);
    fs::resize_file(cut, static_cast<std::uintmax_t>(keep * size));
    std::cout << "kept " << keep * size << " of " << size << " bytes\n";
    ExpectReadError(cut, {"truncated"});
  }
}

TEST(StateFile, NonFiniteValuesAreRejected) {
  const std::string dir = testing::TempDir("state_nan");
  // WriteState refuses non-finite values (below); they are put into copies of a good file.
  WriteState(RichState(), dir + "/good.h5");
  auto corrupt = [&](const std::string& name, const std::string& dataset, size_t index, double value) {
    std::filesystem::copy_file(dir + "/good.h5", dir + "/" + name);
    testing::SetDatasetElement(dir + "/" + name, dataset, index, value);
    return dir + "/" + name;
  };
  ExpectReadError(corrupt("nan_omega.h5", "/disks/omega", 5, std::nan("")), {"/disks/omega", "non-finite", "element 5"});
  ExpectReadError(corrupt("inf_fn.h5", "/contacts/fn", 3, std::numeric_limits<double>::infinity()),
                  {"/contacts/fn", "non-finite"});
  ExpectReadError(corrupt("nan_extra.h5", "/extra/dem_force", 1, std::nan("")), {"/extra/dem_force", "non-finite"});
  // Nothing non-finite is ever written.
  for (int which = 0; which < 3; ++which) {
    State st = RichState();
    if (which == 0) st.omega[5] = std::nan("");
    if (which == 1) st.contacts[3].fn = std::numeric_limits<double>::infinity();
    if (which == 2) st.extra["dem_force"][1] = std::nan("");
    EXPECT_THROW(WriteState(st, dir + "/refused.h5"), InputError);
    EXPECT_FALSE(std::filesystem::exists(dir + "/refused.h5"));
  }
}

// State::Validate names the disk or contact at fault; its messages are composed only when a
// check fails (RequireElse), since it runs on every sub-step's system.
TEST(StateFile, ValidateNamesTheElementAtFault) {
  int composed = 0;
  RequireElse(true, [&] { ++composed; return std::string("never"); });
  EXPECT_EQ(composed, 0);
  try {
    RequireElse(false, [&] { ++composed; return std::string("composed"); });
    ADD_FAILURE() << "RequireElse(false, ...) did not throw";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "composed");
  }
  EXPECT_EQ(composed, 1);
  auto message = [](const State& st) {
    try {
      st.Validate();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string("valid");
  };
  EXPECT_EQ(message(RichState()), "valid");
  State st = RichState();
  st.s[7][1] = std::nan("");
  EXPECT_EQ(message(st), "position of disk 7 is not finite");
  st = RichState();
  st.radius[2] = -1;
  EXPECT_EQ(message(st), "radius of disk 2 must be finite and > 0");
  st = RichState();
  st.contacts[3].ft = std::numeric_limits<double>::infinity();
  EXPECT_EQ(message(st), "history or force of contact 3 is not finite");
  st = RichState();
  st.contacts[1].j = st.contacts[1].i;
  EXPECT_EQ(message(st), "disk index of contact 1 out of range");
  st = RichState();
  st.extra["dem_force"][1] = std::nan("");
  EXPECT_EQ(message(st), "extra data 'dem_force' is not finite at element 1");
}

// Edits a written file with the HDF5 C API to produce a specific corruption.
void Edit(const std::string& path, const std::function<void(hid_t)>& edit) {
  H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
  const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
  ASSERT_GE(f, 0);
  edit(f);
  H5Fclose(f);
}

void ReplaceDoubles(hid_t f, const char* name, const std::vector<hsize_t>& dims) {
  H5Ldelete(f, name, H5P_DEFAULT);
  const hid_t sp = H5Screate_simple(static_cast<int>(dims.size()), dims.data(), nullptr);
  const hid_t d = H5Dcreate2(f, name, H5T_IEEE_F64LE, sp, H5P_DEFAULT, H5P_DEFAULT, H5P_DEFAULT);
  hsize_t count = 1;
  for (auto x : dims) count *= x;
  std::vector<double> ones(count, 1.0);
  H5Dwrite(d, H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, ones.data());
  H5Dclose(d);
  H5Sclose(sp);
}

TEST(StateFile, SchemaViolationsAreRejected) {
  const std::string dir = testing::TempDir("state_schema_bad");
  const State st = RichState();
  const auto n = static_cast<hsize_t>(st.NumDisks());
  auto fresh = [&](const std::string& name) {
    const std::string p = dir + "/" + name + ".h5";
    WriteState(st, p);
    return p;
  };

  std::string p = fresh("version");
  Edit(p, [](hid_t f) {
    const int v = kStateSchemaVersion + 1;
    const hid_t a = H5Aopen(f, "schema_version", H5P_DEFAULT);
    H5Awrite(a, H5T_NATIVE_INT, &v);
    H5Aclose(a);
  });
  ExpectReadError(p, {"schema_version 2"});

  p = fresh("format");
  Edit(p, [](hid_t f) { H5Adelete(f, "format"); });
  ExpectReadError(p, {"not a granprobe state file"});

  p = fresh("missing");
  Edit(p, [](hid_t f) { H5Ldelete(f, "/disks/theta", H5P_DEFAULT); });
  ExpectReadError(p, {"missing dataset /disks/theta"});

  p = fresh("short");
  Edit(p, [&](hid_t f) { ReplaceDoubles(f, "/disks/theta", {n - 1}); });
  ExpectReadError(p, {"/disks/theta", "shape (" + std::to_string(n - 1) + ")",
                      "expected (" + std::to_string(n) + ")"});

  p = fresh("rank");
  Edit(p, [&](hid_t f) { ReplaceDoubles(f, "/disks/v", {n}); });
  ExpectReadError(p, {"/disks/v", "expected (" + std::to_string(n) + ",2)"});

  p = fresh("contacts");
  Edit(p, [&](hid_t f) { ReplaceDoubles(f, "/contacts/ft", {3}); });
  ExpectReadError(p, {"/contacts/ft", "expected (25)"});

  p = fresh("type");
  Edit(p, [&](hid_t f) { ReplaceDoubles(f, "/contacts/i", {25}); });
  ExpectReadError(p, {"/contacts/i", "wrong type"});

  p = fresh("index");
  Edit(p, [&](hid_t f) {
    const hid_t d = H5Dopen2(f, "/contacts/j", H5P_DEFAULT);
    std::vector<int> j(25, static_cast<int>(n));  // one past the last disk
    H5Dwrite(d, H5T_NATIVE_INT, H5S_ALL, H5S_ALL, H5P_DEFAULT, j.data());
    H5Dclose(d);
  });
  ExpectReadError(p, {"contact 0", "out of range"});

  p = fresh("cell");
  Edit(p, [&](hid_t f) { ReplaceDoubles(f, "/cell/h", {2, 2}); });  // all ones: det = 0
  ExpectReadError(p, {"determinant"});
}

TEST(StateFile, WriteIsAtomic) {
  const std::string dir = testing::TempDir("state_atomic");
  const State good = RichState();
  const std::string target = dir + "/keep.h5";
  WriteState(good, target);
  const auto before = fs::file_size(target);
  State bad = good;
  bad.radius[0] = 99.0;
  bad.extra["a/b"] = {1.0};  // invalid dataset name: fails in the middle of the write
  EXPECT_THROW(WriteState(bad, target), InputError);
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"keep.h5"});  // no temporary left
  EXPECT_EQ(fs::file_size(target), before);
  ExpectBitIdentical(good, ReadState(target));  // previous content intact
  EXPECT_THROW(WriteState(good, dir + "/no/such/dir/x.h5"), InputError);
  EXPECT_EQ(Listing(dir), std::vector<std::string>{"keep.h5"});
}

}  // namespace
}  // namespace granprobe
