#pragma once
// The export suite's .vtp reader (both of its files read what the writers wrote).
#include <boost/test/unit_test.hpp>

#include <vtkNew.h>
#include <vtkPolyData.h>
#include <vtkSmartPointer.h>
#include <vtkXMLPolyDataReader.h>

#include <filesystem>

namespace cellrad::testing {

/// Reads a .vtp back; BOOST_REQUIREs that it parsed.
inline vtkSmartPointer<vtkPolyData> read_vtp(const std::filesystem::path& path) {
  vtkNew<vtkXMLPolyDataReader> reader;
  reader->SetFileName(path.c_str());
  reader->Update();
  BOOST_REQUIRE(reader->GetErrorCode() == 0);
  vtkSmartPointer<vtkPolyData> pd = reader->GetOutput();
  BOOST_REQUIRE(pd != nullptr);
  return pd;
}

}  // namespace cellrad::testing
