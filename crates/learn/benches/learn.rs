// placeholder so the workspace parses; the learn engineer replaces it
fn main() {}
