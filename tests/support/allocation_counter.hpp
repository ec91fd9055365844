#pragma once
// Counts the test program's allocations while counting is on, to check that
// hot paths (the integration loop, aero sources) do not allocate. The
// replacement operators are in allocation_counter.cpp, their own translation
// unit so that no caller inlines them; link it into the test program.
namespace storesep::testing {

void StartCountingAllocations();
/// Stops counting and returns the allocations since StartCountingAllocations.
long StopCountingAllocations();

}  // namespace storesep::testing
