//! Where a parsed file's fields are: a map from field path (`plant.measurement_noise`,
//! `variants[1].kp`) to line and column, so that checks made after parsing can point at the
//! value they reject the way the parser's own errors do.
//!
//! Hand-written because ron 0.12 keeps no positions of values: its serde deserializer has no
//! `Spanned<T>`, its `Value` carries none, and its parser (the only thing that knows them) is
//! private. The text has parsed before this runs, so the walk below need not validate: it
//! only has to skip what can hide a `(`, `,` or `:` (strings, raw strings, chars, comments)
//! and follow the nesting.

use std::collections::BTreeMap;
use std::fmt;

/// A place in a file: 1-based line and column (in characters, as ron counts them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct Position {
    /// Line (1-based).
    pub line: usize,
    /// Column (1-based, characters).
    pub column: usize,
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// Where each field of a parsed file is written: a struct field by its path (`plant.scale`,
/// at its name), a list element by its index (`speed_series[1]`, at its first character).
/// Tuples, `Some(…)` and enum variants add nothing to a path (`reference.to` is the `to` of
/// `reference: MinimumJerk(…)`); the entries of a map (`{…}`) are not recorded. A spec edited
/// after parsing [forgets](FieldSpans::forget) the fields it changed.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct FieldSpans(BTreeMap<String, Position>);

impl FieldSpans {
    /// The fields of a RON text that parsed (on other text the map is incomplete, not wrong
    /// in a way that matters: nothing reads it after a failed parse).
    pub fn of_ron(text: &str) -> FieldSpans {
        let tokens = Lexer::new(text).tokens();
        let mut spans = BTreeMap::new();
        let mut stack = vec![Frame::new(Group::Paren, Some(String::new()))];
        for (k, (token, at)) in tokens.iter().enumerate() {
            let Some(top) = stack.last_mut() else { break };
            let first = std::mem::replace(&mut top.fresh, false);
            match token {
                Token::Ident(name)
                    if first
                        && top.group == Group::Paren
                        && matches!(tokens.get(k + 1), Some((Token::Colon, _))) =>
                {
                    if let Some(parent) = &top.path {
                        let path = join(parent, name);
                        spans.entry(path.clone()).or_insert(*at);
                        top.field = Some(path);
                    }
                    continue;
                }
                Token::Comma => {
                    top.index += 1;
                    top.fresh = true;
                    top.field = None;
                    continue;
                }
                Token::Close => {
                    if stack.len() > 1 {
                        stack.pop();
                    }
                    continue;
                }
                _ => {}
            }
            let path = top.element_path();
            if first
                && top.group == Group::Bracket
                && let Some(path) = &path
            {
                spans.entry(path.clone()).or_insert(*at);
            }
            if let Token::Open(group) = token {
                stack.push(Frame::new(*group, path));
            }
        }
        FieldSpans(spans)
    }

    /// Where `field` is written, if it is.
    pub fn get(&self, field: &str) -> Option<Position> {
        self.0.get(field).copied()
    }

    /// Drops `field`, what it holds and what holds it (`plant.scale.kappa` drops
    /// `plant.scale` too): after an edit, none of them is where the file says.
    pub fn forget(&mut self, field: &str) {
        self.0.retain(|path, _| {
            let inside = path
                .strip_prefix(field)
                .is_some_and(|rest| rest.is_empty() || rest.starts_with(['.', '[']));
            let holds = field
                .strip_prefix(path.as_str())
                .is_some_and(|rest| rest.starts_with(['.', '[']));
            !(inside || holds)
        });
    }

    /// The recorded fields and where they are, by path.
    pub fn iter(&self) -> impl Iterator<Item = (&str, Position)> {
        self.0.iter().map(|(path, at)| (path.as_str(), *at))
    }
}

fn join(parent: &str, name: &str) -> String {
    if parent.is_empty() {
        name.to_owned()
    } else {
        format!("{parent}.{name}")
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Group {
    /// `(…)`: a struct, tuple, enum variant or `Some`.
    Paren,
    /// `[…]`: a list.
    Bracket,
    /// `{…}`: a map.
    Brace,
}

/// One open group of the walk.
struct Frame {
    group: Group,
    /// The group's path; `None` inside a map (nothing recorded).
    path: Option<String>,
    /// Which element (commas so far).
    index: usize,
    /// The current element's field path, once its `name:` is seen.
    field: Option<String>,
    /// No token of the current element yet.
    fresh: bool,
}

impl Frame {
    fn new(group: Group, path: Option<String>) -> Frame {
        Frame {
            group,
            path,
            index: 0,
            field: None,
            fresh: true,
        }
    }

    /// The path of what the current element holds.
    fn element_path(&self) -> Option<String> {
        if let Some(field) = &self.field {
            return Some(field.clone());
        }
        match self.group {
            Group::Paren => self.path.clone(),
            Group::Bracket => self.path.as_ref().map(|p| format!("{p}[{}]", self.index)),
            Group::Brace => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
enum Token {
    Open(Group),
    Close,
    Comma,
    Colon,
    Ident(String),
    /// A number, string, char or anything else that is one value.
    Atom,
}

struct Lexer {
    chars: Vec<char>,
    i: usize,
    at: Position,
}

impl Lexer {
    fn new(text: &str) -> Lexer {
        Lexer {
            chars: text.chars().collect(),
            i: 0,
            at: Position { line: 1, column: 1 },
        }
    }

    fn peek(&self, k: usize) -> Option<char> {
        self.chars.get(self.i + k).copied()
    }

    fn bump(&mut self) -> Option<char> {
        let c = self.peek(0)?;
        self.i += 1;
        if c == '\n' {
            self.at = Position {
                line: self.at.line + 1,
                column: 1,
            };
        } else {
            self.at.column += 1;
        }
        Some(c)
    }

    fn bump_while(&mut self, keep: impl Fn(char) -> bool) {
        while self.peek(0).is_some_and(&keep) {
            self.bump();
        }
    }

    fn tokens(mut self) -> Vec<(Token, Position)> {
        let mut out = Vec::new();
        while self.skip_blank() {
            let at = self.at;
            if let Some(token) = self.token() {
                out.push((token, at));
            }
        }
        out
    }

    /// Skips whitespace and comments (block comments nest); whether anything is left.
    fn skip_blank(&mut self) -> bool {
        loop {
            self.bump_while(char::is_whitespace);
            match (self.peek(0), self.peek(1)) {
                (Some('/'), Some('/')) => self.bump_while(|c| c != '\n'),
                (Some('/'), Some('*')) => {
                    let mut depth = 0usize;
                    loop {
                        match (self.peek(0), self.peek(1)) {
                            (Some('/'), Some('*')) => depth += 1,
                            (Some('*'), Some('/')) => depth -= 1,
                            (None, _) => return false,
                            _ => {
                                self.bump();
                                continue;
                            }
                        }
                        self.bump();
                        self.bump();
                        if depth == 0 {
                            break;
                        }
                    }
                }
                (c, _) => return c.is_some(),
            }
        }
    }

    /// The token at the cursor (`None` for what only looks like one: an attribute).
    fn token(&mut self) -> Option<Token> {
        let c = self.peek(0)?;
        let structural = match c {
            '(' => Some(Token::Open(Group::Paren)),
            '[' => Some(Token::Open(Group::Bracket)),
            '{' => Some(Token::Open(Group::Brace)),
            ')' | ']' | '}' => Some(Token::Close),
            ',' => Some(Token::Comma),
            ':' => Some(Token::Colon),
            _ => None,
        };
        if let Some(token) = structural {
            self.bump();
            return Some(token);
        }
        match (c, self.peek(1), self.peek(2)) {
            ('"', _, _) => self.quoted('"'),
            ('\'', _, _) => self.quoted('\''),
            ('b', Some(q @ ('"' | '\'')), _) => {
                self.bump();
                self.quoted(q);
            }
            ('r', Some('"' | '#'), _) | ('b', Some('r'), Some('"' | '#')) => {
                if c == 'b' {
                    self.bump();
                }
                return Some(self.raw());
            }
            ('#', _, _) => {
                self.attribute();
                return None;
            }
            _ if c.is_alphabetic() || c == '_' => {
                let start = self.i;
                self.bump_while(|c| c.is_alphanumeric() || c == '_');
                return Some(Token::Ident(self.chars[start..self.i].iter().collect()));
            }
            _ => self.bump_while(|c| !(c.is_whitespace() || "()[]{},:\"'/".contains(c))),
        }
        Some(Token::Atom)
    }

    /// A string or char from its opening quote, escapes included.
    fn quoted(&mut self, quote: char) {
        self.bump();
        while let Some(c) = self.bump() {
            match c {
                '\\' => {
                    self.bump();
                }
                _ if c == quote => return,
                _ => {}
            }
        }
    }

    /// From the `r`: a raw string (`r"…"`, `r#"…"#`) or a raw identifier (`r#name`).
    fn raw(&mut self) -> Token {
        self.bump();
        let hashes = (0..).take_while(|&k| self.peek(k) == Some('#')).count();
        if self.peek(hashes) != Some('"') {
            self.bump();
            let start = self.i;
            self.bump_while(|c| c.is_alphanumeric() || "_.+-".contains(c));
            return Token::Ident(self.chars[start..self.i].iter().collect());
        }
        for _ in 0..=hashes {
            self.bump();
        }
        while let Some(c) = self.bump() {
            if c == '"' && (0..hashes).all(|k| self.peek(k) == Some('#')) {
                for _ in 0..hashes {
                    self.bump();
                }
                break;
            }
        }
        Token::Atom
    }

    /// `#![enable(…)]`, skipped whole.
    fn attribute(&mut self) {
        self.bump_while(|c| c == '#' || c == '!');
        if self.peek(0) == Some('[') {
            self.bump_while(|c| c != ']');
            self.bump();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(spans: &FieldSpans, field: &str) -> (usize, usize) {
        let p = spans
            .get(field)
            .unwrap_or_else(|| panic!("{field} not in {spans:?}"));
        (p.line, p.column)
    }

    #[test]
    fn fields_are_found_past_comments_strings_and_nesting() {
        let text = r##"#![enable(implicit_some)]
// plant: (robot: "commented out"),
Scenario(
    name: "a: b, (c",   /* robot: "no" /* nested: ( */ still: [ */
    description: r#"raw "plant: (" string"#,
    robot: "robots/x.ron",
    plant: (
        scale: Some((kappa: 0.5)),
        measurement_noise: [0.1, 0.2, 0.3], // noise: 1
        initial_error: [1e-3, -2e-3],
    ),
    reference: MinimumJerk(from: [0.0, 'x'], to: [1.0, ':'], duration: 2.0),
    controller: (gain: NormOptimal(q: 1.0), initial_guess: Baseline),
    variants: [(name: "→ú: (", kp: 25.0), (name: "b", r#kv: 1.0)],
    speed_series: [2.0, 4.0],
    set: {"plant.seed": (3), "x": [1]},
)
"##;
        let spans = FieldSpans::of_ron(text);
        assert_eq!(at(&spans, "name"), (4, 5));
        assert_eq!(at(&spans, "robot"), (6, 5));
        assert_eq!(at(&spans, "plant"), (7, 5));
        assert_eq!(at(&spans, "plant.scale"), (8, 9));
        assert_eq!(at(&spans, "plant.scale.kappa"), (8, 22));
        assert_eq!(at(&spans, "plant.measurement_noise"), (9, 9));
        assert_eq!(at(&spans, "plant.initial_error"), (10, 9));
        assert_eq!(at(&spans, "reference.to"), (12, 46));
        assert_eq!(at(&spans, "reference.duration"), (12, 62));
        assert_eq!(at(&spans, "controller.gain.q"), (13, 36));
        assert_eq!(at(&spans, "controller.initial_guess"), (13, 45));
        assert_eq!(at(&spans, "variants[0]"), (14, 16));
        assert_eq!(at(&spans, "variants[0].kp"), (14, 32));
        assert_eq!(at(&spans, "variants[1].kv"), (14, 55));
        assert_eq!(at(&spans, "speed_series[1]"), (15, 25));
        // Nothing from comments, strings or the map; list elements by index only.
        let fields: Vec<&str> = (spans.iter().map(|(p, _)| p))
            .filter(|p| !p.ends_with(']'))
            .collect();
        assert_eq!(
            fields,
            [
                "controller",
                "controller.gain",
                "controller.gain.q",
                "controller.initial_guess",
                "description",
                "name",
                "plant",
                "plant.initial_error",
                "plant.measurement_noise",
                "plant.scale",
                "plant.scale.kappa",
                "reference",
                "reference.duration",
                "reference.from",
                "reference.to",
                "robot",
                "set",
                "speed_series",
                "variants",
                "variants[0].kp",
                "variants[0].name",
                "variants[1].kv",
                "variants[1].name",
            ]
        );
    }

    #[test]
    fn forgetting_a_field_forgets_what_it_holds_and_what_holds_it() {
        let mut spans = FieldSpans::of_ron(
            "(plant: (scale: (kappa: 1.0, mass: 2.0), seed: 1), planted: 2, variants: [(kp: 1.0)])",
        );
        spans.forget("plant.scale.kappa");
        let left: Vec<&str> = spans.iter().map(|(p, _)| p).collect();
        assert_eq!(
            left,
            [
                "plant.scale.mass",
                "plant.seed",
                "planted",
                "variants",
                "variants[0]",
                "variants[0].kp"
            ]
        );
        spans.forget("variants");
        spans.forget("plant.seed");
        let left: Vec<&str> = spans.iter().map(|(p, _)| p).collect();
        assert_eq!(left, ["plant.scale.mass", "planted"]);
    }
}
