// Test-only: counts heap allocations made through operator new in this
// process, to prove that a hot path allocates nothing. Linking the
// `servobench_allocation_counter` object library replaces the global
// operator new / delete of the test binary.
#pragma once

namespace servobench::testing {

// Number of operator new calls since the process started.
long HeapAllocations();

}  // namespace servobench::testing
