#pragma once
// Runs a command line (stdout and stderr together) and returns its exit status and output, for tests of the tools.
#include <sys/wait.h>

#include <cstdio>
#include <string>

struct RunResult {
  int status;
  std::string output;
};

inline RunResult run_command(const std::string& command) {
  RunResult r{-1, ""};
  FILE* p = popen((command + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) r.output += buf;
  const int st = pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  return r;
}
