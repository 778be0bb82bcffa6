// A minimal XML well-formedness checker for the SVG files the evaluator writes (tests only):
// one root element, balanced and matching tags, quoted attributes without duplicates, and only
// the five predefined entities or character references in text and attribute values.
#pragma once

#include <cctype>
#include <map>
#include <set>
#include <string>
#include <vector>

namespace l2f::test {

struct XmlCheck {
  std::string error;  // empty when well formed
  std::string root;
  std::map<std::string, int> element_counts;
  std::vector<std::string> texts;  // character data, entities as written
};

inline XmlCheck check_xml(const std::string& s) {
  XmlCheck r;
  std::size_t i = 0;
  std::vector<std::string> stack;
  bool root_closed = false;
  auto fail = [&](const std::string& what) {
    r.error = what + " at offset " + std::to_string(i);
    return r;
  };
  auto name_char = [](char c) { return std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == ':' || c == '.'; };
  auto valid_entities = [](const std::string& t) {
    for (std::size_t k = 0; k < t.size(); ++k) {
      if (t[k] != '&') continue;
      const auto end = t.find(';', k);
      if (end == std::string::npos) return false;
      const std::string e = t.substr(k + 1, end - k - 1);
      static const std::set<std::string> known{"amp", "lt", "gt", "quot", "apos"};
      if (!known.count(e) && !(e.size() > 1 && e[0] == '#')) return false;
      k = end;
    }
    return true;
  };
  while (i < s.size()) {
    if (s[i] != '<') {
      const auto next = s.find('<', i);
      const std::string text = s.substr(i, next == std::string::npos ? std::string::npos : next - i);
      if (!valid_entities(text)) return fail("bad entity in text");
      bool blank = true;
      for (char c : text)
        if (!std::isspace(static_cast<unsigned char>(c))) blank = false;
      if (!blank) {
        if (stack.empty()) return fail("text outside the root element");
        r.texts.push_back(text);
      }
      i = next == std::string::npos ? s.size() : next;
      continue;
    }
    if (s.compare(i, 5, "<?xml") == 0) {
      if (i != 0) return fail("XML declaration not at the start");
      const auto end = s.find("?>", i);
      if (end == std::string::npos) return fail("unterminated declaration");
      i = end + 2;
      continue;
    }
    if (s.compare(i, 4, "<!--") == 0) {
      const auto end = s.find("-->", i);
      if (end == std::string::npos) return fail("unterminated comment");
      i = end + 3;
      continue;
    }
    if (s.compare(i, 2, "</") == 0) {
      std::size_t k = i + 2;
      while (k < s.size() && name_char(s[k])) ++k;
      const std::string name = s.substr(i + 2, k - i - 2);
      while (k < s.size() && std::isspace(static_cast<unsigned char>(s[k]))) ++k;
      if (k >= s.size() || s[k] != '>') return fail("bad end tag");
      if (stack.empty() || stack.back() != name) return fail("end tag </" + name + "> does not match");
      stack.pop_back();
      if (stack.empty()) root_closed = true;
      i = k + 1;
      continue;
    }
    // Start or empty-element tag.
    std::size_t k = i + 1;
    while (k < s.size() && name_char(s[k])) ++k;
    const std::string name = s.substr(i + 1, k - i - 1);
    if (name.empty()) return fail("empty tag name");
    if (stack.empty() && (root_closed || !r.root.empty())) return fail("second root element <" + name + ">");
    std::set<std::string> attributes;
    bool empty_element = false;
    for (;;) {
      while (k < s.size() && std::isspace(static_cast<unsigned char>(s[k]))) ++k;
      if (k >= s.size()) return fail("unterminated tag <" + name + ">");
      if (s[k] == '>') {
        ++k;
        break;
      }
      if (s.compare(k, 2, "/>") == 0) {
        k += 2;
        empty_element = true;
        break;
      }
      const std::size_t a = k;
      while (k < s.size() && name_char(s[k])) ++k;
      const std::string attribute = s.substr(a, k - a);
      if (attribute.empty()) return fail("bad attribute in <" + name + ">");
      if (!attributes.insert(attribute).second) return fail("duplicate attribute " + attribute);
      if (k >= s.size() || s[k] != '=') return fail("attribute " + attribute + " without =");
      ++k;
      if (k >= s.size() || (s[k] != '"' && s[k] != '\'')) return fail("unquoted attribute " + attribute);
      const char quote = s[k];
      const auto end = s.find(quote, k + 1);
      if (end == std::string::npos) return fail("unterminated attribute " + attribute);
      const std::string value = s.substr(k + 1, end - k - 1);
      if (value.find('<') != std::string::npos || !valid_entities(value))
        return fail("bad character in attribute " + attribute);
      k = end + 1;
    }
    if (r.root.empty()) r.root = name;
    ++r.element_counts[name];
    if (!empty_element)
      stack.push_back(name);
    else if (stack.empty())
      root_closed = true;
    i = k;
  }
  if (!stack.empty()) return fail("unclosed element <" + stack.back() + ">");
  if (r.root.empty()) return fail("no root element");
  return r;
}

}  // namespace l2f::test
