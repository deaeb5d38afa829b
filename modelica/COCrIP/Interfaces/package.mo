within COCrIP;
package Interfaces "Connectors and partial models"
end Interfaces;
