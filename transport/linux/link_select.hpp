// feedrig-fw / feedrig-plant: which link a run uses (--link lcm, the default, or
// --link can). The LCM options parser does not know --link, so the choice is
// taken out of argv here; the CAN entry points parse (and accept) it themselves.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace feedrig::linksel {

enum class Link { kLcm, kCan };

// Scans argv for "--link X" / "--link=X". Unknown or missing value: message, exit 2.
// For LCM, `rest` is argv without the --link option (what the LCM parser gets).
inline Link select(int argc, char** argv, const char* prog, std::vector<char*>& rest) {
  Link link = Link::kLcm;
  rest.clear();
  rest.push_back(argv[0]);
  for (int i = 1; i < argc; ++i) {
    std::string v;
    if (std::strcmp(argv[i], "--link") == 0) {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s: --link needs a value: lcm (the default) or can\n", prog);
        std::exit(2);
      }
      v = argv[++i];
    } else if (std::strncmp(argv[i], "--link=", 7) == 0) {
      v = argv[i] + 7;
    } else {
      rest.push_back(argv[i]);
      continue;
    }
    if (v == "lcm") {
      link = Link::kLcm;
    } else if (v == "can") {
      link = Link::kCan;
    } else {
      std::fprintf(stderr, "%s: --link: unknown link '%s' (lcm, the default, or can)\n", prog, v.c_str());
      std::exit(2);
    }
  }
  rest.push_back(nullptr);
  if (link == Link::kLcm) {
    for (size_t i = 1; i + 1 < rest.size(); ++i) {
      if (std::strcmp(rest[i], "-h") == 0 || std::strcmp(rest[i], "--help") == 0) {
        std::printf("%s --link lcm|can: the link (default lcm; `%s --link can --help` for the CAN options)\n",
                    prog, prog);
        break;
      }
    }
  }
  return link;
}

}  // namespace feedrig::linksel
