#pragma once
// Error types shared by every module.
//
// InputError is bad input from a user or a file (a missing folder, a corrupt frame, a
// malformed JSON field). Its message is one line naming the file, frame or field; the CLI
// turns it into exit code 2 and the GUI into a dialog. Bugs are assertions, not InputErrors.

#include <stdexcept>
#include <string>

namespace mirrorcap {

class InputError : public std::runtime_error {
 public:
  explicit InputError(const std::string& message) : std::runtime_error(message) {}
};

// For Check(std::string* why) functions: stores `message` in *why (if given), returns false.
inline bool FailCheck(std::string* why, const std::string& message) {
  if (why) *why = message;
  return false;
}

// Throws InputError("<context>: <message>") when `ok` is false.
void Require(bool ok, const std::string& context, const std::string& message);

}  // namespace mirrorcap
