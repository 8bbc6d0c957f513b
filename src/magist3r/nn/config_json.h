// What the networks' JSON configurations share (torch-free): parsing with the
// file named in every error, the optional "config" wrapper of the parity
// vector files, and integers that must be integers (4.5 is an error, not 4).
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace magist3r::nn {

// The configuration object of `text`: the document itself, or its "config"
// member when it has one. Throws naming `source` and `what` (the network)
// when the text is not JSON or not an object.
nlohmann::json ParseConfigObject(const std::string& text, const std::string& source, const std::string& what);

// The text of a configuration file; throws naming it when unreadable.
std::string ReadConfigFile(const std::string& path, const std::string& what);

// An integer field within +-2^20; throws naming `source` and `key` otherwise.
int ConfigInt(const nlohmann::json& value, const std::string& key, const std::string& source);

}  // namespace magist3r::nn
