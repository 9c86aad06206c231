#pragma once
// Helpers shared by the benchmark programs: machine / commit description for the result files.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <string>
#include <thread>

namespace hsbc_bench {

inline std::string run_cmd(const char* cmd) {
  std::string out;
  if (FILE* p = popen(cmd, "r")) {
    char buf[256];
    while (fgets(buf, sizeof buf, p)) out += buf;
    pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

inline std::string machine() {
  // A VM may name every CPU generation alike ("AMD EPYC"), so the family and model numbers follow the name: they
  // tell e.g. a Zen 4 (family 25) from a Zen 5 (family 26), whose speeds and rounding differ.
  std::ifstream f("/proc/cpuinfo");
  std::string line, model = "unknown CPU", family, number;
  auto value = [&]() { return line.substr(line.find(':') + 2); };
  while (std::getline(f, line)) {  // the first processor's block holds all three
    if (line.rfind("model name", 0) == 0) model = value();
    else if (line.rfind("cpu family", 0) == 0) family = value();
    else if (line.rfind("model", 0) == 0 && line.find("name") == std::string::npos) number = value();
    if (model != "unknown CPU" && !family.empty() && !number.empty()) break;
  }
  if (!family.empty()) model += " (family " + family + ", model " + number + ")";
  return model + ", " + std::to_string(std::thread::hardware_concurrency()) + " hardware threads";
}

inline std::string commit() {
  const std::string c = run_cmd("git rev-parse --short HEAD 2>/dev/null");
  const std::string dirty = run_cmd("git status --porcelain 2>/dev/null | head -1");
  return (c.empty() ? "unknown" : c) + (dirty.empty() ? "" : " (with uncommitted changes)");
}

/// Parses key=value arguments into `args` (which holds every known key with its default). False (after printing
/// the usage line) on an unknown key or a malformed argument.
inline bool parse_args(int argc, char** argv, std::map<std::string, std::string>& args, const char* usage) {
  for (int i = 1; i < argc; ++i) {
    const std::string s = argv[i];
    const auto eq = s.find('=');
    if (eq == std::string::npos || !args.count(s.substr(0, eq))) {
      std::cerr << "usage: " << usage << "\n";
      return false;
    }
    args[s.substr(0, eq)] = s.substr(eq + 1);
  }
  return true;
}

inline std::string today() { return run_cmd("date -u +%Y-%m-%dT%H:%MZ"); }

}  // namespace hsbc_bench
