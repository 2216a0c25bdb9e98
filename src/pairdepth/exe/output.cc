#include "pairdepth/exe/output.h"

#include <cstdarg>
#include <cstdio>

namespace pairdepth {

void Print(const char* format, ...) {
  va_list args;
  va_start(args, format);
  std::vfprintf(stdout, format, args);
  va_end(args);
}

void PrintText(const std::string& text, bool newline) {
  std::fwrite(text.data(), 1, text.size(), stdout);
  if (newline) std::fputc('\n', stdout);
  std::fflush(stdout);
}

}  // namespace pairdepth
