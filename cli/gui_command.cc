// `mirrorcap gui [session-dir | video | image-folder]`: starts the operator application
// (docs/gui.md). The GUI is a program of its own, build/mirrorcap-gui (Qt), so this CLI builds
// and runs without Qt; the subcommand replaces this process with mirrorcap-gui found beside
// the mirrorcap binary.

#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "commands.h"
#include "mirrorcap/common/errors.h"

namespace mirrorcap::cli {

namespace {

void AddGuiCommand(CLI::App& app, Runner& run) {
  auto session = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("gui", "Open the operator application (mirrorcap-gui)");
  cmd->add_option("session", *session,
                 "Session folder to open (from mirrorcap track), or a take (video file or image "
                 "folder) without one: the GUI asks for its layout and rig and tracks it first");
  cmd->callback([session, &run] {
    run = [session] {
      std::error_code ec;
      const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
      const std::filesystem::path gui = (ec ? std::filesystem::path(".") : self.parent_path()) /
                                        "mirrorcap-gui";
      if (!std::filesystem::exists(gui))
        throw InputError("gui: " + gui.string() +
                         " is missing: this build has no GUI (configure with Qt 6 Widgets "
                         "installed, MIRRORCAP_BUILD_GUI=ON)");
      std::vector<std::string> args = {gui.string()};
      if (!session->empty()) args.push_back(*session);
      std::vector<char*> argv;
      for (std::string& a : args) argv.push_back(a.data());
      argv.push_back(nullptr);
      ::execv(gui.c_str(), argv.data());
      throw std::runtime_error("gui: cannot start " + gui.string() + ": " + std::strerror(errno));
    };
  });
}

}  // namespace

MIRRORCAP_REGISTER_COMMAND(47, AddGuiCommand);

}  // namespace mirrorcap::cli
