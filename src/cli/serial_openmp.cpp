// The CLI's OpenMP regions, run on the calling thread without entering the OpenMP runtime.
//
// granprobe has no OpenMP code of its own. Its only OpenMP user is CHOLMOD, whose supernodal
// factorization opens a parallel region (`parallel for num_threads(4) if (...)`) around each
// supernode's zeroing and scatter and each descendant's assembly: 14 869 regions in the
// factorization of a 5600-disk stiffness matrix, almost all of them with the `if` false.
// libgomp runs such a region as a team of one, yet still allocates the team and ends it at a
// barrier that wakes its waiters with a futex system call: 244 000 system calls on the
// 5600-disk α = 90° probe, 12 % of its CPU (docs/performance.md, issue 12).
//
// main() already allows no active parallel level (every region runs on one thread, see
// main.cpp); this definition, in the executable, takes precedence over libgomp's for every
// shared library the CLI loads (ELF symbol interposition), and runs the region's body directly.
// Inside it omp_get_num_threads() is 1 and omp_get_thread_num() 0, as in a team of one, so the
// results are bit-identical. GOMP_parallel is the entry point GCC emits for `parallel` and for
// `parallel for` with a static schedule, the only ones CHOLMOD 3 uses; the library and the
// Python module do not carry this file, they leave OpenMP to their host.
extern "C" void GOMP_parallel(void (*fn)(void*), void* data, unsigned /*num_threads*/,
                              unsigned /*flags*/) {
  fn(data);
}
