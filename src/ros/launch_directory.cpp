// Relative paths in launch arguments: see include/hsbc_alignment/ros/launch_directory.hpp
#include "hsbc_alignment/ros/launch_directory.hpp"

#include <pwd.h>
#include <sys/types.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <sstream>
#include <system_error>
#include <vector>

namespace hsbc_ros {
namespace fs = std::filesystem;

namespace {
std::vector<std::string> command_line(long pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/cmdline", std::ios::binary);
  const std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::string> argv;
  std::string arg;
  for (char c : all) {
    if (c == '\0') {
      argv.push_back(arg);
      arg.clear();
    } else {
      arg += c;
    }
  }
  if (!arg.empty()) argv.push_back(arg);
  return argv;
}

long parent_of(long pid) {  // field 4 of /proc/PID/stat, after the command's name in parentheses
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  const std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const size_t close = stat.rfind(')');
  if (close == std::string::npos) return 0;
  std::istringstream rest(stat.substr(close + 1));
  std::string state;
  long ppid = 0;
  rest >> state >> ppid;
  return ppid;
}

bool is_launcher(const std::vector<std::string>& argv) {  // roslaunch, or python3 /usr/bin/roslaunch (rostest alike)
  for (size_t i = 0; i < argv.size() && i < 2; ++i) {
    const std::string name = fs::path(argv[i]).filename().string();
    if (name == "roslaunch" || name == "rostest") return true;
  }
  return false;
}
}  // namespace

std::string launcher_directory() {
  long pid = static_cast<long>(::getppid());
  for (int depth = 0; depth < 16 && pid > 1; ++depth, pid = parent_of(pid)) {
    if (!is_launcher(command_line(pid))) continue;
    std::error_code ec;
    const fs::path cwd = fs::read_symlink("/proc/" + std::to_string(pid) + "/cwd", ec);
    return ec ? std::string() : cwd.string();
  }
  return "";
}

std::string launch_directory_for(const std::string& here, const std::string& ros_home, const std::string& home,
                                 const std::string& launcher) {
  if (launcher.empty() || here.empty()) return "";
  fs::path rh = !ros_home.empty() ? fs::path(ros_home) : !home.empty() ? fs::path(home) / ".ros" : fs::path();
  if (rh.empty()) return "";
  if (rh.is_relative()) rh = fs::path(launcher) / rh;
  std::error_code ec;
  if (!fs::equivalent(here, rh, ec) || ec) return "";
  if (!fs::is_directory(launcher, ec) || fs::equivalent(here, launcher, ec)) return "";
  return launcher;
}

std::string use_launch_directory() {
  const std::string launcher = launcher_directory();
  if (launcher.empty()) return "";
  std::error_code ec;
  const std::string here = fs::current_path(ec).string();
  if (ec) return "";
  const char* ros_home = std::getenv("ROS_HOME");
  std::string home = std::getenv("HOME") ? std::getenv("HOME") : "";
  if (home.empty())
    if (const passwd* pw = ::getpwuid(::getuid())) home = pw->pw_dir;
  const std::string to = launch_directory_for(here, ros_home ? ros_home : "", home, launcher);
  if (to.empty() || ::chdir(to.c_str()) != 0) return "";
  return to;
}

}  // namespace hsbc_ros
