use toml::de::{DeTable, DeValue};
fn main() {
    let src = std::fs::read_to_string(std::env::args().nth(1).unwrap()).unwrap();
    let root = DeTable::parse(&src).unwrap();
    for (k, v) in root.get_ref().iter() {
        println!("{} key {:?} value {:?}", k.get_ref(), k.span(), v.span());
        if let DeValue::Array(a) = v.get_ref() {
            for e in a.iter() {
                println!("  elem {:?}", e.span());
                if let DeValue::Table(t) = e.get_ref() {
                    for (k2, v2) in t.iter() {
                        println!("    {} {:?} {:?}", k2.get_ref(), k2.span(), v2.span());
                    }
                }
            }
        }
    }
}
