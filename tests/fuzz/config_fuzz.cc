// Fuzz target: the TOML config layer. The input is up to three files separated by a line "@@" (the first
// is loaded, `base = "f1.toml"` chains reach the others, cycles included) and, after a line "@@@", one
// override per line. An accepted config must survive Dump -> FromString -> Dump unchanged, and the trainer's
// sections ([ppo], [network], [run]) are parsed from it.
#include <cstdint>
#include <sstream>
#include <vector>

#include "envs/common/config.h"
#include "tests/fuzz/fuzz_util.h"
#include "trainer/train_config.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace mimicpool;
  const std::string input(reinterpret_cast<const char*>(data), size);
  const size_t cut = input.find("\n@@@\n");
  const std::string files_part = input.substr(0, cut);
  std::vector<std::string> overrides;
  if (cut != std::string::npos) {
    std::istringstream lines(input.substr(cut + 5));
    for (std::string line; std::getline(lines, line);) overrides.push_back(line);
  }
  std::vector<std::string> files;
  for (size_t start = 0;;) {
    const size_t sep = files_part.find("\n@@\n", start);
    files.push_back(files_part.substr(start, sep == std::string::npos ? std::string::npos : sep - start));
    if (sep == std::string::npos || files.size() == 3) break;
    start = sep + 4;
  }
  for (size_t i = 0; i < 3; ++i) {
    const std::string& text = i < files.size() ? files[i] : std::string();
    fuzz::WriteScratch("f" + std::to_string(i) + ".toml", text.data(), text.size());
  }
  const std::string path = fuzz::ScratchDir() + "/f0.toml";
  // Errors name the file they are about: any of the three (a base chain's error may be about a later one).
  fuzz::ExpectCleanError(
      [&] {
        Config c = Config::Load(path);
        try {
          c.ApplyOverrides(overrides);
        } catch (const Error& e) {
          fuzz::Expect(std::string(e.what()).find("override") != std::string::npos ||
                           std::string(e.what()).find(fuzz::ScratchDir()) != std::string::npos,
                       std::string("an override error names neither the override nor the file: ") + e.what());
          return;
        }
        const std::string dumped = c.Dump();
        const Config again = Config::FromString(dumped, path + " (dumped)");
        fuzz::Expect(again.Dump() == dumped, "Dump -> FromString -> Dump changed the config:\n" + dumped);
        ParseTrainConfig(c);
      },
      fuzz::ScratchDir() + "/f");
  return 0;
}
