#include <cellrad/export/atomic_file.h>
#include <cellrad/export/pvd_writer.h>

namespace cellrad::exporting {
namespace {

std::string xml_escaped(const std::string& s) {
  std::string out;
  for (const char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

}  // namespace

Status write_pvd(const std::filesystem::path& path, std::span<const PvdEntry> entries) {
  std::string x = "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n  <Collection>\n";
  for (const auto& e : entries)
    x += "    <DataSet timestep=\"" + std::to_string(e.timestep) + "\" part=\"0\" file=\"" + xml_escaped(e.file) + "\"/>\n";
  x += "  </Collection>\n</VTKFile>\n";
  return write_text_atomically(path, x);
}

}  // namespace cellrad::exporting
