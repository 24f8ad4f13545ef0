fn main() {
    for a in std::env::args().skip(1) {
        match cpfd::case::load_case(std::path::Path::new(&a)) {
            Ok((s, _)) => println!("OK {a}: {s:?}"),
            Err(e) => println!("ERR {e}\n"),
        }
    }
}
