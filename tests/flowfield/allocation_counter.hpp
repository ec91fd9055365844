#pragma once
// Counts the test program's operator new calls while counting is on (the
// replacement operators are in allocation_counter.cpp, their own translation
// unit so that no caller inlines them).
namespace storesep::testing {

void StartCountingAllocations();
/// Stops counting and returns the allocations since StartCountingAllocations.
long StopCountingAllocations();

}  // namespace storesep::testing
