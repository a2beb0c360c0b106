#include "mirrorcap/common/errors.h"

namespace mirrorcap {

void Require(bool ok, const std::string& context, const std::string& message) {
  if (!ok) throw InputError(context + ": " + message);
}

}  // namespace mirrorcap
