// tile_state IN.h5 MX MY OUT.h5: the state repeated MX × MY times in a cell MX × MY as large
// (src/model/tiling.h; an exact equilibrium of the larger cell when IN is one). Used by
// bench/campaign_bench.sh's memory figures at 4 × 5600 = 22 400 disks.
#include <cstdio>
#include <cstdlib>
#include <exception>

#include "src/io/state_file.h"
#include "src/model/tiling.h"

int main(int argc, char** argv) {
  if (argc != 5) {
    std::fprintf(stderr, "usage: tile_state IN.h5 MX MY OUT.h5\n");
    return 2;
  }
  try {
    const granprobe::State st = granprobe::ReadState(argv[1]);
    granprobe::WriteState(granprobe::TileState(st, std::atoi(argv[2]), std::atoi(argv[3])), argv[4]);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tile_state: %s\n", e.what());
    return 2;
  }
  return 0;
}
