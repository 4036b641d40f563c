#include "src/model/tiling.h"

#include "src/model/contacts.h"
#include "src/model/error.h"

namespace granprobe {

State TileState(const State& st, int mx, int my) {
  Require(mx >= 1 && my >= 1, "TileState: copies per direction must be >= 1");
  const int n = st.NumDisks();
  const Mat2 scale = Eigen::Vector2d(mx, my).asDiagonal();
  State out = st;
  out.cell = Cell(st.cell.h() * scale);
  out.reference_cell = Cell(st.reference_cell.h() * scale);
  out.Resize(n * mx * my);
  out.contacts.clear();
  out.contacts.reserve(st.contacts.size() * mx * my);
  out.extra.clear();
  auto first = [&](int a, int b) { return (b * mx + a) * n; };
  auto floordiv = [](int x, int m) { return (x >= 0 ? x : x - m + 1) / m; };
  for (int b = 0; b < my; ++b) {
    for (int a = 0; a < mx; ++a) {
      for (int i = 0; i < n; ++i) {
        const int k = first(a, b) + i;
        out.radius[k] = st.radius[i];
        out.s[k] = Vec2((st.s[i][0] + a) / mx, (st.s[i][1] + b) / my);
        out.theta[k] = st.theta[i];
        out.v[k] = st.v[i];
        out.omega[k] = st.omega[i];
      }
      // The image j + k of a contact from copy (a, b) lies in copy (a + k0, b + k1) mod (mx, my).
      for (Contact c : st.contacts) {
        const int ax = a + c.k[0], by = b + c.k[1];
        const int a2 = ax - mx * floordiv(ax, mx), b2 = by - my * floordiv(by, my);
        c.i += first(a, b);
        c.j += first(a2, b2);
        c.k = Int2(floordiv(ax, mx), floordiv(by, my));
        out.contacts.push_back(c);
      }
    }
  }
  EvaluateContacts(out);
  return out;
}

}  // namespace granprobe
