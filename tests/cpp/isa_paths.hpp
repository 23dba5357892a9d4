#pragma once
// Runs a test body once per instruction-set path this CPU can run, forced as DRAPE_ISA would
// force it, and puts the path used before back.
#include <gtest/gtest.h>

#include "drape/common/isa.hpp"

namespace drape::test {

template <class Body>
void for_each_isa(Body body) {
  const Isa before = active_isa();
  for (int k = 0; k <= int(cpu_isa()); ++k) {
    SCOPED_TRACE(isa_name(Isa(k)));
    force_isa(Isa(k));
    body(Isa(k));
  }
  force_isa(before);
}

}  // namespace drape::test
