// memory.hpp — big arrays on huge pages.
//
// Why: octmesh writes arrays of hundreds of megabytes once each; on a virtual
// machine every first touch of a 4 KiB page is a fault that costs microseconds,
// a fifth of octmesh's time before this. With transparent huge pages in
// "madvise" mode (Debian's default) the kernel backs an advised range with
// 2 MiB pages, 512 times fewer faults. Advice only: where the kernel says no,
// nothing changes.
#pragma once

#include <cstddef>
#include <memory>
#include <type_traits>
#include <utility>
#include <vector>

namespace lm {

// Advises the kernel to back the whole 2 MiB pages inside [DATA, DATA + BYTES)
// with huge pages. Call it before the range is first written. No effect for
// ranges under 4 MiB or where the advice is refused.
void advise_huge_pages(void* data, std::size_t bytes);

// Every big allocation on huge pages: glibc's malloc advises transparent huge
// pages for the chunks it maps itself only when the tunable
// glibc.malloc.hugetlb=1 is set at process start (GLIBC_TUNABLES), so the
// process restarts itself once (exec of /proc/self/exe with the same
// arguments) with it added. Reading a 1.3 GB mesh went from 18 to 7.6 s with
// it. The tools that read whole meshes call it first thing in main() (before
// MPI would start); octmesh does not: it advises its own big arrays
// (reserve_huge), and the tunable's rounding of every large chunk to 2 MiB
// pages raised its peak from 298 to 313 bytes per cell; nor does layermesh,
// which ran a tenth faster without it (its main.cpp). It does nothing when
// the tunable is already there, when LM_NO_HUGE_PAGES is set, or when the exec
// fails (the process then goes on with small pages).
void restart_with_huge_page_malloc();

// One malloc arena for every thread (glibc's M_ARENA_MAX = 1). Why: a worker
// thread's own arena keeps what it freed resident, release_free_heap() or
// not: octmesh's peak was 12.6 MB higher with two threads than with one at
// 1.2M cells (303 against 290 bytes per cell), for the same time. Its big
// arrays are mapped on their own, so the one arena's lock is seldom taken.
// Call it first thing in main(), before any thread starts.
void use_one_malloc_arena();

// Keeps what the heap frees for the allocations that follow, instead of
// handing it back to the kernel at once (glibc's M_TRIM_THRESHOLD 1 GiB,
// M_TOP_PAD 64 MiB, and M_MMAP_THRESHOLD at its ceiling, 32 MiB, so that
// arrays below it come from the heap and not from mappings of their own).
// Why: on this class of virtual machine every page the kernel hands out
// anew costs a fault and its zeroing, and the tools build and drop the same
// arrays again and again (layermesh rebuilds its mesh a dozen times): on
// the benchmark's flange layermesh took 224k page faults, 78k with this,
// and half the system time; octmesh at 1.2M cells on one thread a tenth
// less (0.80 -> 0.72 s). The peak is the same within a few MB. release_free_heap()
// still gives the free pages back where a caller wants them gone. Call it
// first thing in main(), before any thread starts.
void reuse_freed_heap();

// Hands the heap's free pages back to the kernel (glibc's malloc_trim). Why:
// a structure of many small blocks (an OpenVDB grid's leaves, 2 KiB each)
// freed in the middle of a run leaves its pages in the heap, where the big
// arrays allocated next (mapped on their own) cannot reuse them, so the peak
// keeps them. Returns nothing; a no-op where there is nothing to give back.
void release_free_heap();

// An allocator whose construct() without arguments default-initialises, so
// that resize() leaves elements of trivial types unwritten. Why: on this
// class of virtual machine the first touch of fresh memory costs about a
// second per GB in the kernel, and resize()'s zeroing touches it all on one
// thread; left unwritten, the pages are first touched by the loop that fills
// them, on every core. Only for arrays that are filled completely before
// they are read.
template <typename T>
struct FillLaterAllocator : std::allocator<T> {
  template <typename U>
  struct rebind {
    using other = FillLaterAllocator<U>;
  };
  FillLaterAllocator() = default;
  template <typename U>
  FillLaterAllocator(const FillLaterAllocator<U>&) noexcept {}
  template <typename U>
  void construct(U* p) noexcept(std::is_nothrow_default_constructible_v<U>) {
    ::new (static_cast<void*>(p)) U;
  }
  template <typename U, typename... Args>
  void construct(U* p, Args&&... args) {
    ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
  }
};
template <typename T>
using FillLaterVector = std::vector<T, FillLaterAllocator<T>>;

// V.reserve(COUNT), then the advice on the new buffer (when it is fresh).
template <typename T>
void reserve_huge(std::vector<T>& v, std::size_t count) {
  const bool fresh = v.capacity() < count;
  v.reserve(count);
  if (fresh) advise_huge_pages(v.data(), v.capacity() * sizeof(T));
}

}  // namespace lm
