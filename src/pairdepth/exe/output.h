#pragma once
// The command line's one channel for results. What a command found — tables, figures,
// "wrote PATH" — goes to stdout through these two functions; diagnostics, warnings and
// progress go through spdlog, which writes stderr (util/logging.h). So
// `pairdepth align … > result.txt` captures exactly the results, and --quiet and
// --log-level act on everything else. main.cc's last-resort "error: …" line is the one
// direct write to stderr.

#include <string>

namespace pairdepth {

// printf-style formatted text to stdout.
void Print(const char* format, ...) __attribute__((format(printf, 1, 2)));

// `text` to stdout as it is; `newline` appends '\n'.
void PrintText(const std::string& text, bool newline = false);

}  // namespace pairdepth
