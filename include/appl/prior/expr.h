// Expressions of the prior-program language: tokenizer, parser and syntax tree.
//
//   expr    := or
//   or      := and ('||' and)*          and := cmp ('&&' cmp)*
//   cmp     := add (('<' | '<=' | '>' | '>=' | '==' | '!=') add)?
//   add     := mul (('+' | '-') mul)*    mul := unary (('*' | '/') unary)*
//   unary   := ('-' | '!') unary | postfix
//   postfix := primary ('.' NAME ['(' args ')'] | '[' INT ']')*
//   primary := NUMBER | STRING | NAME | NAME '(' args ')' | '(' expr ')' | '[' args ']'
//   args    := [expr (',' expr)*]
//
// Names are observation fields of the task's schema, `let` names, frame names (with
// methods, e.g. C.vec(v)), `obs` (the whole observation) and function names.  The parser
// only builds the tree; compile.h resolves names and types.
#pragma once

#include <memory>
#include <string>
#include <vector>

namespace appl::prior {

/// A syntax-tree node.  `pos` is the 0-based character offset in the source text.
struct Expr {
  enum class Kind {
    kNumber,     ///< number
    kString,     ///< "text"
    kName,       ///< name
    kCall,       ///< name(args)
    kMethod,     ///< args[0].name(args[1..])  (object is args[0])
    kMember,     ///< args[0].name             (.x, .y, .z, .w, frame members)
    kIndex,      ///< args[0][index]
    kUnary,      ///< op args[0]               ('-' or '!')
    kBinary,     ///< args[0] op args[1]
    kVector,     ///< [args...]
  };
  Kind kind;
  int pos = 0;
  double number = 0;
  int index = 0;
  std::string name;  ///< name, function, method, member, string value or operator
  std::vector<std::unique_ptr<Expr>> args;
};

using ExprPtr = std::unique_ptr<Expr>;

/// Parses `text`; throws appl::Error "at column C: <what was expected>, got '<token>'".
ExprPtr ParseExpr(const std::string& text);

/// Canonical text of a tree (fully parenthesized binary operations), for messages and
/// for hashing.
std::string ToString(const Expr& e);

}  // namespace appl::prior
