#include "drape/io/file.hpp"

#include <filesystem>
#include <fstream>

#include "drape/error.hpp"

namespace drape {

std::string read_file(const std::string& path, std::size_t max_bytes, const std::string& limit_text) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw Error(path + ": no such file");
  const auto size = std::filesystem::file_size(path, ec);
  if (ec) throw Error(path + ": cannot read file size");
  if (size > max_bytes) throw Error(path + ": larger than " + limit_text);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open file");
  std::string bytes(size, '\0');
  in.read(bytes.data(), std::streamsize(size));
  if (!in) throw Error(path + ": read failed");
  return bytes;
}

void write_file_atomically(const std::string& path, std::string_view bytes) {
  const std::string tmp = path + ".tmp-drape";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw Error(path + ": cannot open for writing");
    out.write(bytes.data(), std::streamsize(bytes.size()));
    if (!out) {
      out.close();
      std::error_code ec;
      std::filesystem::remove(tmp, ec);
      throw Error(path + ": write failed");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::filesystem::remove(tmp, ec);
    throw Error(path + ": cannot replace file");
  }
}

}  // namespace drape
