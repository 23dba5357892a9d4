#pragma once
// One exception type for everything the core rejects: bad files, bad motion, bad arguments,
// a rollout that diverged. Messages name the file, joint, tensor or frame at fault.
#include <stdexcept>
#include <string>

namespace drape {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A rollout state became NaN or infinite; `frame` and `batch` say where.
class NonFiniteError : public Error {
 public:
  NonFiniteError(const std::string& what, long frame, long batch)
      : Error(what), frame(frame), batch(batch) {}
  long frame;
  long batch;
};

}  // namespace drape
